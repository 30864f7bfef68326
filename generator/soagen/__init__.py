"""soagen: Spatial Operator Algebra equation generator for multibody dynamics.

The pipeline, one package a stage (docs/design.md): :mod:`soagen.model` (parse and
validate a topology file) -> :mod:`soagen.dynamics` (spatial operators, tree dynamics,
constraints) -> :mod:`soagen.codegen` (named CasADi Functions, files, C) ->
:mod:`soagen.runtime` (load, compile, simulate); :mod:`soagen.reference` holds the
independent numpy solutions, :mod:`soagen.validate` compares the two, and
:mod:`soagen.pipeline` and :mod:`soagen.cli` sit on top. :mod:`soagen.numerics` is the
small shared numerics under them all.
"""

__version__ = "0.1.0"
