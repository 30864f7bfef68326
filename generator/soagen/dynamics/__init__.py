"""Stages 2-4, the symbolic dynamics: spatial operators, tree dynamics, constraints.

Written once over the algebra interface SymPy and CasADi SX share (``algebra``): the
operators ``phi``, ``H``, spatial inertias (``spatial``, ``joints``), the recursions over
the tree (``tree``, ``forces``), the closure rows, six-step dynamics and reaction forces
(``constraints``), and the numeric analysis made at generation time (``analysis``: rank,
self-stress, partition). May import: ``soagen.model``, ``soagen.numerics``.
"""
