"""The independent numerical solutions every generated model is compared with.

numpy only: a body-frame Featherstone tree (``numeric``), a KKT least-squares solve of
closed chains with every load a free body (``numeric_closure``) and the reduced-order
(SVD) model of paper 000 (``reduced_order``). They share nothing with the symbolic path
but the parsed topology. May import: ``soagen.model``, ``soagen.numerics``; never the
dynamics, codegen or runtime (an import-linter contract in pyproject.toml enforces it).

Each entry point sits on a chain of layers, one module each, lowest first:

* ``numeric.NumericModel``: ``spatial_np`` (3D / 6D and SO(3) helpers), ``bodies``
  (``TreeBodies``: the evaluated bodies, tips, force elements, rolling contacts),
  ``tree_kinematics`` (``TreeKinematics``), ``tree_forces`` (``TreeForces``), ``numeric``
  (RNEA, CRBA, forward / inverse dynamics, reactions, energy);
* ``numeric_closure.ClosedChainNumeric``: ``grasps`` (``ClosureLoads``: the loads and
  grasps, the loads' kinematics and inertia), ``closure_kinematics``
  (``ClosureKinematics``: constraints, closure, assembly), ``numeric_closure`` (the KKT
  dynamics, grasp wrenches, reactions, energy).
"""
