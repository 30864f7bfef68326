"""Plain-numpy numerical solution of a topology's tree dynamics (the reference model).

This module is an independent check on the symbolic pipeline: it shares only the parsed
:class:`~soagen.model.topology.Topology` with it and follows Featherstone, *Rigid Body Dynamics
Algorithms* (2008) in body coordinates — 6D Plücker transforms, the recursive
Newton-Euler algorithm (RNEA) for inverse dynamics and the composite-rigid-body algorithm
(CRBA) for the mass matrix.

Conventions
-----------
* Spatial motion vectors are ``[omega; v]`` (rad/s; m/s of the point at the frame origin),
  spatial force vectors ``[n; f]`` (N m about the frame origin; N), both in the axes of
  the frame they are expressed in. ``X = plucker(E, r)`` maps motion vectors from frame A
  to frame B, where ``E`` rotates A coordinates into B coordinates and ``r`` is B's origin
  relative to A's origin in A coordinates; ``X.T`` maps force vectors from B to A.
* Every link has its own frame (its joint frame after the joint's motion). A joint maps
  the fixed joint frame J to the link frame: revolute ``R = Rot(axis, q)``, prismatic
  ``p = axis q``, spherical ``R = R_a(q1) R_b(q2) R_c(q3)`` for ``sequence`` "abc", fixed
  none. The parent of an arm's first link is the world, or the link its base sits on
  (``arm.base_body``); its tree transform contains the arm's base placement. rpy means
  ``Rz(yaw) Ry(pitch) Rx(roll)``.
* Gravity enters as a fictitious upward acceleration of the world (Featherstone §5.3).
* Generalized coordinates ``q`` are ordered arm by arm, base to tip (``topology.dof_names``);
  ``qd`` is their time derivative (for spherical joints the Euler-angle rates).
* Force elements (``topology.forces``) act at points fixed on links, loads or the world.
  A load is not a body of this tree: its points are carried by the tip frame T of its
  first grasp's arm, with the load frame ``R_WL = R_WT R_LT^T``, ``p_WL = p_T - R_WL p_LT``.
  Each point force ``f`` (world axes) adds ``J_point^T f`` to the joint forces, with the
  point Jacobian from this module's own kinematics.

Rolling bases
-------------
An arm with ``arm.rolling`` has a wheel, link ``arm.rolling.wheel`` of the arm, joined to
its parent by a *rolling contact* (joint kind ``rolling``; ``sequence`` "zxy", radius
``r``) with the three angles heading ``q1`` (about world z), camber ``q2`` and spin ``q3``
(about the 2nd and 3rd axes ``b`` = x, ``c`` = y of the sequence). The arm's base is the
ground contact ``G = (x, y, Z)`` on the plane z = Z, whose material point has zero
velocity; ``(x, y)`` are part of the configuration: ``q`` is the joint coordinates (``nv``
of them) followed by ``(x, y)`` of every rolling contact in arm order
(``nq = nv + 2 n_wheels``, the topology's ``position_names``); ``qd`` and ``qdd`` are joint
rates only. The links before the wheel (none, or a few) are *tire links*: prismatic
joints with frames at the contact, parallel to the world (no offset, no rpy); the first
sits at ``G`` (its tree placement is ``(1, G)``), and they translate the wheel's contact
point to ``P' = G + sum_i a_i q_i``. Without tire links ``P' = G`` and the wheel's parent
is the world. Derived here (not taken from elsewhere):

* the link frame is the wheel centre ``C = P' + rho``, ``rho = R_z(q1) R_b(q2) [0, 0, r]``,
  its axes ``R = R_z(q1) R_b(q2) R_c(q3)`` (the parent has world axes); in link axes
  ``rho_L = R^T rho = R_c(q3)^T [0, 0, r]`` depends on the spin only;
* no slip relative to the parent: the wheel's material point at ``P'`` (``-rho_L`` from
  the link origin) moves with the parent (at rest for the world, the tire links'
  velocity ``sum a_i qd_i`` otherwise), so the joint's relative twist in link coordinates
  is ``[w; w x rho_L]``, ``w = A(q) qd`` (``A``: the spherical joint's angular subspace),
  i.e. ``S = [A; -skew(rho_L) A]``, and the joint transform is ``X_up = plucker(R^T, rho)``
  (``plucker(R^T, G + rho)`` from the world);
* the link frame is body fixed, so its spatial acceleration in link coordinates is
  ``X_up a_parent + S qdd + c_J + v x (S qd)`` (Featherstone's recursion) with
  ``c_J = dS/dt qd = [Adot qd; Adot qd x rho_L + w x rho_L_dot]``,
  ``rho_L_dot = -(e_c x rho_L) q3d``: for the world as parent (``v = S qd``) this is
  ``d/dt (S qd)``; for a translating tire parent ``[0; u]`` (parent axes) the derivative
  of ``v = [0; R^T u] + S qd`` adds exactly ``[0; R^T u_dot] - [0; w x R^T u] =
  X_up a_parent + v x (S qd)``. (A tire link's frame slides with ``G``, but a translating
  body's spatial velocity and acceleration are the same at every point.) Its classical
  form gives the material contact point the acceleration ``-w x ((e_c q3d) x rho_L)``
  relative to the parent (``r s^2`` towards the centre when rolling straight at spin rate
  ``s``), not zero;
* the contact point moves on the ground with ``G_dot = R (e_c x rho_L) q3d = (h x rho)
  q3d`` (``h = R e_c`` the axle; :meth:`NumericModel.contact_rates`); ``q_dot = N(q) qd``
  (:meth:`NumericModel.position_rate_map`);
* a pose change at fixed contact: ``dC/dq_i = (A_i x rho_L)`` (link axes) for heading and
  camber, 0 for the spin, a tire coordinate translates by its axis, and ``dG/d(x, y) =
  e_x, e_y`` translates the whole arm: the configuration Jacobian
  :meth:`NumericModel.tip_pose_jacobian` (``tip_jacobian = tip_pose_jacobian N``).

Tire, terrain and rolling resistance. ``arm.rolling.tire`` names a tire joint (axis
``[0, 0, 1]``; coordinate ``z``, stiffness ``k``, rest ``z0``, damping ``c``); the terrain
``h(x, y)`` (an expression over the parameters and the contact's ``x, y``) lifts the
ground end of its spring and damper: ``T_tire = -k (z - z0 - h) - c (zd - h_dot)``,
``h_dot = h_x x_dot + h_y y_dot`` with ``(x_dot, y_dot) = G_dot`` (a unilateral tire:
``max(0, T_tire)`` while ``z - h < z0``, else 0; potential ``k (z - z0 - h)^2 / 2``,
unilateral: only while ``z - h < z0``). The gradient is exact: SymPy differentiates the
terrain once per model (:func:`soagen.reference.bodies._terrain_function`). Without damping
the terrain does the power ``dE/dt = T_tire h_dot`` on the system. The rolling resistance adds
``-f_r N r s / sqrt(s^2 + s_0^2)`` to the spin's generalized force (``s = q3d``,
``N = T_tire``), a torque between the wheel and its parent (:meth:`NumericModel.tire_forces`
gives ``T_tire``, ``h``, ``h_dot``).

The ground's contact force on a wheel arm (:meth:`NumericModel.contact_forces`) is the
force part of the spatial force the RNEA transmits from the world to the arm's first link
(the first tire link at ``G``, or the wheel), ``R_first f[3:]``, in the wheel's heading
frame: rows ``[R_z(q1) x; R_z(q1) y; world z]`` components, ``q1`` the wheel's heading.
With massless tire links it is the tire joints' spring-damper forces.

Modules
-------
:class:`NumericModel` is the top of a chain of layers, one module each:
:class:`~soagen.reference.bodies.TreeBodies` (the evaluated bodies, tips, force elements
and rolling contacts), :class:`~soagen.reference.tree_kinematics.TreeKinematics` (joint
motions, poses, Jacobians, rates), :class:`~soagen.reference.tree_forces.TreeForces`
(joint springs, tires on the terrain, rolling resistance, force elements) and this module
(RNEA, CRBA, forward and inverse dynamics, base wrenches and contact forces, energy). The
3D / 6D helpers are in :mod:`soagen.reference.spatial_np`.
"""

from __future__ import annotations

import math

import numpy as np

from soagen.reference.spatial_np import crf, crm
from soagen.reference.tree_forces import TreeForces

__all__ = ["NumericModel"]


class NumericModel(TreeForces):
    """Numerical tree dynamics of a :class:`Topology` at fixed parameter values.

    ``params`` overrides the topology's parameter defaults (unknown names are an error).
    Units are SI: q in rad (revolute, spherical) or m (prismatic), generalized forces in
    N m or N, wrenches ``[torque; force]`` in N m and N, everything world-frame unless
    stated otherwise.

    With rolling arms (module doc, "Rolling bases") every method taking ``q`` takes the
    full configuration (``nq`` entries: the ``nv`` joint coordinates, then ``(x, y)`` of
    every contact point, ``topology.position_names``); ``qd``, ``qdd`` and generalized
    forces have ``nv`` entries. ``wheels`` are the rolling contacts' bodies in arm order,
    ``n_wheels`` their number. Without rolling arms ``nq == nv``.
    """

    # ------------------------------------------------------------------ dynamics

    def _rnea(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, f_ext: list[np.ndarray] | None
    ) -> np.ndarray:
        """Featherstone's RNEA; ``f_ext[i]`` is the force on body i in link coordinates."""
        return self._rnea_wrenches(q, qd, qdd, f_ext)[0]

    def _rnea_wrenches(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        qdd: np.ndarray,
        f_ext: list[np.ndarray] | None,
        inertial: bool = True,
    ) -> tuple[np.ndarray, list[np.ndarray]]:
        """RNEA: generalized forces and the spatial force each joint passes to its body.

        ``forces[i]`` (link-i coordinates, about the link origin) is what the parent (the
        world for a base joint) applies to body i across joint i. ``inertial=False`` is the
        static pass: no inertia and no gravity, only ``f_ext`` (for self-stresses).
        """
        kin = self._kinematics(q, qd)
        a_world = np.concatenate([np.zeros(3), -self.gravity])
        acc: list[np.ndarray] = []
        forces: list[np.ndarray] = []
        for i, body in enumerate(self.bodies):
            a_parent = a_world if body.parent < 0 else acc[body.parent]
            v_j = kin.s[i] @ qd[body.dofs]
            a = kin.x_up[i] @ a_parent + kin.s[i] @ qdd[body.dofs] + kin.c_j[i]
            a = a + crm(kin.v[i]) @ v_j
            acc.append(a)
            f = body.inertia @ a + crf(kin.v[i]) @ body.inertia @ kin.v[i]
            if not inertial:
                f = np.zeros(6)
            forces.append(f if f_ext is None else f - f_ext[i])
        tau = np.zeros(self.nv)
        for i in reversed(range(len(self.bodies))):
            body = self.bodies[i]
            tau[body.dofs] = kin.s[i].T @ forces[i]
            if body.parent >= 0:
                forces[body.parent] = forces[body.parent] + kin.x_up[i].T @ forces[i]
        return tau, forces

    def mass_matrix(self, q: object) -> np.ndarray:
        """Joint-space inertia ``M(q)`` (nv x nv) by the CRBA (kg m^2, kg m, kg)."""
        kin = self._kinematics(self._positions(q))
        composite = [b.inertia.copy() for b in self.bodies]
        for i in reversed(range(len(self.bodies))):
            parent = self.bodies[i].parent
            if parent >= 0:
                composite[parent] += kin.x_up[i].T @ composite[i] @ kin.x_up[i]
        m = np.zeros((self.nv, self.nv))
        for i, body in enumerate(self.bodies):
            f = composite[i] @ kin.s[i]
            block = kin.s[i].T @ f
            m[body.dofs, body.dofs] = 0.5 * (block + block.T)  # exactly symmetric
            j = i
            while self.bodies[j].parent >= 0:
                f = kin.x_up[j].T @ f
                j = self.bodies[j].parent
                block = f.T @ kin.s[j]
                m[body.dofs, self.bodies[j].dofs] = block
                m[self.bodies[j].dofs, body.dofs] = block.T
        return m

    def bias_forces(self, q: object, qd: object) -> np.ndarray:
        """``C(q, qd)`` (nv): Coriolis, centrifugal and gravity forces (RNEA at qdd = 0)."""
        q_, qd_ = self._positions(q), self._vector(qd, "qd")
        return self._rnea(q_, qd_, np.zeros(self.nv), None)

    def forward_dynamics(self, q: object, qd: object, tau: object) -> np.ndarray:
        """Joint accelerations ``qdd = M^-1 (T - C)`` (rad/s^2 or m/s^2)."""
        rhs = self.joint_forces(q, qd, tau) - self.bias_forces(q, qd)
        return np.linalg.solve(self.mass_matrix(q), rhs)

    def _tip_forces(self, q: np.ndarray, tip_wrenches: object) -> list[np.ndarray]:
        """Link-coordinate forces of the environment on the tip bodies (``-F_t``)."""
        wrenches = np.asarray(tip_wrenches, dtype=float).reshape(len(self.tips), 6)
        poses = self.body_poses(q)
        f_ext = [np.zeros(6) for _ in self.bodies]
        for tip, wrench in zip(self.tips, wrenches, strict=True):
            r_n, _ = poses[tip.body]
            x = self._tip_transform(tip, r_n)  # force transform tip(world axes) -> link: x.T
            f_ext[tip.body] = f_ext[tip.body] - x.T @ wrench
        return f_ext

    def inverse_dynamics(
        self, q: object, qd: object, qdd: object, tip_wrenches: object | None = None
    ) -> np.ndarray:
        """Generalized forces ``M qdd + C + J^T F_t`` (N m or N) by the RNEA.

        ``tip_wrenches`` (n_arms x 6, or flat) is ``F_t``: per arm ``[torque; force]`` at the
        tip point in world axes that the tip applies to its environment.
        """
        q_, qd_, qdd_ = self._positions(q), self._vector(qd, "qd"), self._vector(qdd, "qdd")
        f_ext = None if tip_wrenches is None else self._tip_forces(q_, tip_wrenches)
        return self._rnea(q_, qd_, qdd_, f_ext)

    # ------------------------------------------------------------------ reactions

    def _contact_rows(self, q: np.ndarray, forces: list[np.ndarray]) -> np.ndarray:
        """``(3, n_wheels)``: the force parts of the base joints' wrenches, heading frame.

        The base joint is the rolling arm's first (at the contact ``G``), the heading the
        wheel's.
        """
        poses = self.body_poses(q)
        out = np.zeros((3, self.n_wheels))
        for k, (i, arm) in enumerate(zip(self.wheels, self.rolling, strict=True)):
            world = poses[arm.first][0] @ forces[arm.first][3:]  # ground -> first link at G
            heading = q[self.bodies[i].dofs][0]
            c, s = math.cos(heading), math.sin(heading)
            out[:, k] = [c * world[0] + s * world[1], -s * world[0] + c * world[1], world[2]]
        return out

    def contact_forces_for_motion(
        self,
        q: object,
        qd: object,
        qdd: object,
        tau: object,
        tip_wrenches: object | None = None,
    ) -> np.ndarray:
        """Ground forces on the wheels ``(3, n_wheels)`` (N) for a given motion.

        Inverse dynamics (Newton-Euler of every wheel's subtree) at ``(q, qd, qdd)``,
        with the force elements (``tau`` holds their inputs) and the tip wrenches
        ``F_t`` (n_arms x 6, ``[torque; force]`` at the tip, world axes, applied by the tip
        to its environment, as in :meth:`inverse_dynamics`). Rows as
        :meth:`contact_forces`.
        """
        q_, qd_, qdd_ = self._positions(q), self._vector(qd, "qd"), self._vector(qdd, "qdd")
        f_ext = self._element_body_forces(q_, qd_, self._inputs(tau))
        if tip_wrenches is not None:
            f_tip = self._tip_forces(q_, tip_wrenches)
            f_ext = [a + b for a, b in zip(f_ext, f_tip, strict=True)]
        return self._contact_rows(q_, self._rnea_wrenches(q_, qd_, qdd_, f_ext)[1])

    def base_wrenches_for_motion(
        self,
        q: object,
        qd: object,
        qdd: object,
        tau: object,
        tip_wrenches: object | None = None,
    ) -> np.ndarray:
        """Per arm ``(6, n_arms)``: the wrench its base passes to its first link.

        ``[torque; force]`` (N m, N) about the first link's origin, world axes, by the
        Newton-Euler pass of :meth:`contact_forces_for_motion` (same arguments).
        """
        q_, qd_, qdd_ = self._positions(q), self._vector(qd, "qd"), self._vector(qdd, "qdd")
        f_ext = self._element_body_forces(q_, qd_, self._inputs(tau))
        if tip_wrenches is not None:
            f_tip = self._tip_forces(q_, tip_wrenches)
            f_ext = [a + b for a, b in zip(f_ext, f_tip, strict=True)]
        return self._base_rows(q_, self._rnea_wrenches(q_, qd_, qdd_, f_ext)[1])

    def _base_rows(self, q: np.ndarray, forces: list[np.ndarray]) -> np.ndarray:
        """``(6, n_arms)``: the first bodies' joint wrenches ``forces`` in world axes."""
        poses = self.body_poses(q)
        out = np.zeros((6, len(self.first_bodies)))
        for a, i in enumerate(self.first_bodies):
            r = poses[i][0]
            out[:3, a], out[3:, a] = r @ forces[i][:3], r @ forces[i][3:]
        return out

    def base_wrenches(self, q: object, qd: object, tau: object) -> np.ndarray:
        """:meth:`base_wrenches_for_motion` for the motion :meth:`forward_dynamics` gives."""
        return self.base_wrenches_for_motion(q, qd, self.forward_dynamics(q, qd, tau), tau)

    def contact_forces(self, q: object, qd: object, tau: object) -> np.ndarray:
        """Ground force on every wheel ``(3, n_wheels)`` (N) of the tree, arm order.

        Rows: the components along ``R_z(heading) x`` (longitudinal), ``R_z(heading) y``
        (lateral) and world z (normal) of the force the ground applies to the arm's first
        link at the contact ``G`` (the wheel, or the first tire link; ``heading`` is the
        wheel's), for the motion :meth:`forward_dynamics` gives (``R_z(heading) x`` is the
        rolling direction). Loads are not bodies of this tree (see the module doc); a
        rolling resistance (``damping`` on the contact, or ``rolling.resistance``) is a
        couple and not part of the force.
        """
        qdd = self.forward_dynamics(q, qd, tau)
        return self.contact_forces_for_motion(q, qd, qdd, tau)

    def energy(self, q: object, qd: object) -> tuple[float, float]:
        """``(kinetic, potential)`` in J; potential: gravity, joint and element springs.

        A tire spring's ground end sits on the terrain: ``k (z - z0 - h(x, y))^2 / 2``.
        """
        q_, qd_ = self._positions(q), self._vector(qd, "qd")
        kin = self._kinematics(q_, qd_)
        kinetic = sum(0.5 * v @ b.inertia @ v for v, b in zip(kin.v, self.bodies, strict=True))
        shift, _ = self._terrain_shift(q_, np.zeros(self.nv))
        stretch = q_[: self.nv] - shift - self.rest
        stretch = np.where(self.unilateral, np.minimum(stretch, 0.0), stretch)
        potential = 0.5 * float(np.sum(self.stiffness * stretch**2))
        for body, (r, p) in zip(self.bodies, self.body_poses(q_), strict=True):
            potential -= body.mass * float(self.gravity @ (p + r @ body.com))
        potential += self.element_potential(q_)
        return float(kinetic), potential
