"""Stage 1, the model: parse and validate a topology file into a frozen ``Topology``.

Entry points in ``parse`` (``parse_topology``, ``load_topology``, ``check_parameter_values``),
the data classes in ``topology``. The steps, in order: ``yaml_lines`` (the line-tracking
YAML loader), ``urdf`` (URDF arms; ``urdf_read``, ``urdf_chain``), ``structure`` (the JSON
Schema of ``schema`` with its messages), ``builder`` (plain data -> data classes) and
``checks`` (meaning); ``expressions`` is the expression language of topology values.
Each error is one line: ``file:line: problem (fix)``.
May import: ``soagen.numerics`` only. Everything else imports from here.
"""
