"""Stage 7, the runtime: use a generated model folder without the symbolic stages.

Loading a folder and compiling its C (``model``), integration with the closure held
(``integrate``), scenarios to CSV and plots (``scenario``), linearisation in the
independent coordinates (``linearize``). May import: ``soagen.codegen`` (templates of
the compiled bindings), ``soagen.model``, ``soagen.numerics``; never the dynamics.
"""
