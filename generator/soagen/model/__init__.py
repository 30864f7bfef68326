"""Stage 1, the model: parse and validate a topology file into a frozen ``Topology``.

The line-tracking YAML loader, the JSON Schema, the expression language of topology
values, the checks (each error one line: ``file:line: problem (fix)``) and URDF arms.
May import: ``soagen.numerics`` only. Everything else imports from here.
"""
