"""Stages 5-6, state space and emission: named casadi.Functions, files, C.

``build`` turns the dynamics into the model's functions (``ode``, ``fd``, ``ode_ind``,
reaction forces, ...), ``discrete`` the per-stage MPC functions, ``split`` cuts large
functions for the C compiler, ``equations`` prints the SymPy back end's equations, and
``emit`` writes the model folder (``.casadi``, C, ``model.json``). Emission does no
algebra. May import: ``soagen.dynamics``, ``soagen.model``, ``soagen.numerics``.
"""
