"""The independent numerical solutions every generated model is compared with.

numpy only: a body-frame Featherstone tree (``numeric``), a KKT least-squares solve of
closed chains with every load a free body (``numeric_closure``) and the reduced-order
(SVD) model of paper 000 (``reduced_order``). They share nothing with the symbolic path
but the parsed topology. May import: ``soagen.model``, ``soagen.numerics``; never the
dynamics, codegen or runtime (an import-linter contract in pyproject.toml enforces it).
"""
