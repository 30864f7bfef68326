"""Plain-numpy numerical solution of closed chains: arms whose tips hold loads.

An independent check on the symbolic closed-chain path: it shares only the parsed
:class:`~soagen.model.topology.Topology` with it and reuses
:class:`soagen.reference.numeric.NumericModel`
(the numpy tree-dynamics reference) for everything about the arms.

Model
-----
Every load is a **free rigid body** with its own six velocity coordinates

    ``V_c = [omega_c; v_c]``  (rad/s, m/s), world axes, reference point = the load's
    centre of mass (so ``v_c`` is the COM velocity),

and its acceleration ``a_c = dV_c/dt = [domega_c/dt; a_com]`` (classical COM
acceleration, rad/s^2, m/s^2). Its Newton-Euler equations about the COM are

    ``M_c a_c + b_c = sum_i X_i^T lambda_i``,  ``M_c = diag(I_W, m 1)``,
    ``b_c = [omega x I_W omega; -m g]``,  ``I_W = R_WL I_L R_WL^T``,

where ``lambda_i = [n_i; f_i]`` (N m, N; world axes, moment about the tip point of grasp
``i``) is the wrench that arm ``i``'s tip applies to the load, and
``X_i = [[1, 0], [-skew(r_i), 1]]`` (``r_i = p_Ti - p_com``) transports the load's twist
from its COM to the tip point, so ``X_i^T`` transports the wrench back to the COM.

A rigid grasp ``i`` welds its arm's tip frame ``T_i`` to the load: six velocity
constraints

    ``J_i qd - X_i V_c = 0``

with ``J_i`` the arm's tip Jacobian (rows ``[omega; v_tip]``, world axes). Differentiating,
the acceleration constraint is ``J_i qdd - X_i a_c + gamma_i = 0`` with the exact
velocity-product term ``gamma_i = Jdot_i qd - [0; omega_c x rdot_i]``, ``rdot_i = v_Ti - v_c``
(``Jdot_i qd`` from :meth:`NumericModel.tip_bias_accelerations`, no differencing).

Grasp types (``Grasp.kind``; a load's first grasp is always rigid). A further grasp keeps
a subset / projection ``P_i`` (``n_i x 6``, orthonormal rows) of those six rows,
``P_i (J_i qd - X_i V_c) = 0``, in this row order:

* ``rigid`` (6): ``P_i = 1``;
* ``ball`` (3): the linear rows, ``[0, 1]``: the tip point moves with the load's material
  point ``p_WL + R_WL p_LTi``; the relative rotation is free;
* ``revolute`` (5): ``[b_x^T, 0; b_y^T, 0; 0, 1]`` with ``b_x, b_y`` the x and y axes of the
  grasp frame ``G_i = L (R_LTi, p_LTi)`` in world axes (fixed in the load): the point
  coincides and the relative angular velocity is free only about the hinge axis ``b_z``
  (= the tip frame's z on a consistent state). As ``db_j/dt = omega_c x b_j``, the
  angular rows of ``gamma_i`` are ``b_j . (Jdot_i qd)_omega + (omega_c x b_j) . (omega_Ti -
  omega_c)``.

The transmitted wrench is ``P_i^T lambda_i`` (a pure force for a ball grasp, no torque
about the axis for a revolute one), always returned as a 6-vector ``[torque; force]``.
With ``S = blockdiag(P_i)`` (:meth:`ClosedChainNumeric.constraint_selection`) the stacked
constraint Jacobian is ``G = S G_6``, ``G_6`` the all-rigid one.

Stacking the grasps, ``G = [G_q, G_c]`` acts on ``[qd; V_c]``, and the dynamics are the
KKT system

    ``[[M, 0, G_q^T], [0, M_c, G_c^T], [G_q, G_c, 0]] [qdd; a_c; lambda]``
    ``= [T - C; -b_c; -gamma]``,

the arm rows being ``M qdd + C + J^T F_t = T`` with ``F_t = P^T lambda`` (the convention of
:meth:`NumericModel.inverse_dynamics`: the wrench the tip applies to its environment).

Solution method
---------------
The KKT system is solved by the null-space method on the SVD ``G = U S V^T``: singular
values ``<= rcond * s_max`` are treated as zero (redundant constraints), ``a`` is the
particular solution ``-V_r S_r^-1 U_r^T gamma`` plus the null-space part that solves the
reduced (positive definite) mass matrix ``N^T M N``, and ``lambda = U_r S_r^-1 V_r^T (f - M a)``.
So ``lambda`` lies in ``range(G)``, orthogonal to every self-stress (``null(G^T)``): it is
the minimum-norm multiplier, and redundant constraints leave the motion unchanged. The
default ``rcond = 1e-10`` sits far above the rounding level at which exactly redundant
rows appear (``~1e-15 s_max``; a state consistent to ``1e-13`` perturbs them by about as
much) and far below the singular values of a non-singular grasp configuration
(``~1e-2 .. 1``, lengths in m); a configuration within ``1e-10`` of a singularity is
singular to within the accuracy claimed anyway.

The load pose is not a state of its own: it follows from the **first** grasp of the load,
``R_WL = R_WT1 R_LT1^T``, ``p_WL = p_T1 - R_WL p_LT1``, and so does ``V_c``. On consistent
states (:meth:`ClosedChainNumeric.project_consistent`) every grasp gives the same.

Rolling bases
-------------
Arms on rolling contacts (see :mod:`soagen.reference.numeric`, "Rolling bases") add the contact
points' ground coordinates to the configuration: every ``q`` here has ``nq`` entries (the
``nv`` joints, then ``(x, y)`` per contact, arm order), while ``qd``, ``qdd`` and the
constraint Jacobians' velocity columns stay ``nv``. The velocity constraints are those of
the tip twists as above (``J`` is the velocity Jacobian, no slip built in); the
position-level closure depends on all of q, and :meth:`ClosedChainNumeric.closure_jacobian`
is its derivative over all ``nq`` entries (the tree's configuration Jacobian), so that
``closure_jacobian(q) @ N(q) == velocity_constraint(q)`` on a closed pose, ``q_dot = N qd``
(:meth:`NumericModel.position_rate_map`). :meth:`ClosedChainNumeric.project_consistent`
moves the contacts too (minimum-norm Newton steps over all of q).

Tire links (prismatic links between the contact and the wheel, with a terrain under the
tire spring and a rolling resistance on the spin; :mod:`soagen.reference.numeric`) are joints of the
arms like any other: their coordinates are in q and qd, their forces in the tree's
``joint_forces``, and the contacts' (x, y) columns of the closure Jacobian come from the
first tire link. Nothing here changes for them.

Contact forces (:meth:`ClosedChainNumeric.contact_forces`): the KKT solution's joint
accelerations and minimum-norm grasp wrenches, then each wheel arm's Newton-Euler
(inverse dynamics of its subtree with its tip wrench) gives the ground's force on the
wheel. A self-stress of the grasps (``null(G^T)``) that reaches the ground (for the
two-wheeled cart: equal and opposite lateral forces along the line through both contact
points, reacted by the axle) makes those components indeterminate; they take the value of
the minimum-norm ``lambda`` (the minimum is over the grasp wrenches, not over the contact
forces themselves). :meth:`ClosedChainNumeric.contact_force_self_stresses` gives how each
self-stress changes the contact forces, so which combinations are determinate. With
massless tire links between the ground and the wheels the contact forces are the tire
joints' spring-damper forces, which no self-stress changes: all are determinate (for
the two-wheeled cart on x, y, z tire links ``G`` has full rank, no self-stress at all).

Modules
-------
:class:`ClosedChainNumeric` is the top of a chain of layers, one module each:
:class:`~soagen.reference.grasps.ClosureLoads` (the tree, the evaluated loads and grasps,
the loads' poses, twists and inertia),
:class:`~soagen.reference.closure_kinematics.ClosureKinematics` (the grasp constraints,
the closure residual and its Jacobian, the assembly of consistent states) and this module
(the KKT dynamics, the grasp wrenches, the reactions at the bases, the ground and the
pseudo joints, energy).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from soagen.reference.closure_kinematics import ClosureKinematics, svd_rank
from soagen.reference.numeric import NumericModel
from soagen.reference.spatial_np import transport

__all__ = ["ClosedChainNumeric"]


# --------------------------------------------------------------------------- linear algebra


def _solve_constrained(
    m: np.ndarray, f: np.ndarray, g: np.ndarray, gamma: np.ndarray, rcond: float
) -> tuple[np.ndarray, np.ndarray]:
    """Solve ``M a + G^T lam = f``, ``G a = -gamma`` with the minimum-norm ``lam``.

    Null-space method on the SVD of ``G`` (see the module doc). ``M`` must be positive
    definite on ``null(G)``. Returns ``(a, lam)``.
    """
    n = m.shape[0]
    if g.shape[0] == 0:
        return np.linalg.solve(m, f), np.zeros(0)
    u, s, vt, rank = svd_rank(g, rcond)
    ur, sr, vr, basis = u[:, :rank], s[:rank], vt[:rank].T, vt[rank:].T
    a = vr @ (-(ur.T @ gamma) / sr)
    if rank < n:
        reduced = basis.T @ m @ basis
        reduced = 0.5 * (reduced + reduced.T)
        a = a + basis @ np.linalg.solve(reduced, basis.T @ (f - m @ a))
    lam = ur @ ((vr.T @ (f - m @ a)) / sr)
    return a, lam


class ClosedChainNumeric(ClosureKinematics):
    """Numerical dynamics of a :class:`Topology` whose loads close kinematic loops.

    ``params`` overrides parameter defaults as in :class:`NumericModel` (``self.tree``).
    ``rcond`` is the relative singular-value cut-off of the constraint Jacobians.
    Coordinates: ``q`` (nq: the joints, then the rolling contacts' (x, y)) and ``qd``
    (nv) as in the tree; ``V_c`` / ``a_c`` per load
    ``[omega; v_com]`` / ``[domega/dt; a_com]`` in world axes at the load's COM. Grasps are
    numbered load by load in file order; wrenches are ``[torque; force]`` (N m, N) at the
    tip point in world axes, applied by the tip to the load.

    Grasp types (``Grasp.kind``: rigid / ball / revolute, see the module doc) set each
    grasp's number of constraint rows: ``grasp_rows[i]`` is grasp ``i``'s slice of the rows
    of :meth:`constraint_jacobian` (``n_constraints`` in all), ``closure_rows[i]`` its
    slice of :meth:`closure_residual` / :meth:`velocity_constraint` (``n_closure`` in all;
    empty for a load's first grasp).
    """

    # ------------------------------------------------------------------ dynamics

    def forward_dynamics(
        self, q: object, qd: object, tau: object
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Constrained forward dynamics on a consistent state ``(q, qd)``.

        Returns ``(qdd, alpha_c, grasp_wrenches)``: joint accelerations (nv), load
        accelerations ``(n_loads, 6)`` ``[domega/dt; a_com]`` (world, COM) and the
        minimum-norm grasp wrenches ``(n_grasps, 6)`` ``[torque; force]`` at each tip point
        (world axes) that the tip applies to the load. The minimum is taken over all
        grasps (the load is a free body); redundant constraints do not change ``qdd``. A ball
        grasp's wrench has no torque, a revolute grasp's none about its hinge axis.
        """
        q_, qd_ = self._positions(q), self._split(qd, "qd")
        qdd, alpha, wrenches = self._kkt(q_, qd_, tau)
        return qdd, alpha, self._on_load_forces_moved(q_, qd_, tau, wrenches)

    def _kkt(
        self, q: np.ndarray, qd: np.ndarray, tau: object
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The free-load KKT solve: ``(qdd, alpha_c, wrenches)`` as the tree applies them.

        The first grasp's wrench still carries the force elements on its load (the tree
        applies those through the carrier arm); :meth:`forward_dynamics` takes them off.
        """
        f = self.tree.joint_forces(q, qd, tau) - self.tree.bias_forces(q, qd)
        nv, nc = self.nv, self.n_load_coords
        m = np.zeros((nv + nc, nv + nc))
        m[:nv, :nv] = self.tree.mass_matrix(q)
        m[nv:, nv:] = self.load_mass_matrix(q)
        rhs = np.concatenate([f, -self.load_bias_forces(q, qd)])
        a, lam = _solve_constrained(
            m, rhs, self.constraint_jacobian(q), self.constraint_bias(q, qd), self.rcond
        )
        wrenches = (self.constraint_selection(q).T @ lam).reshape(-1, 6)
        return a[:nv], a[nv:].reshape(-1, 6), wrenches

    def _tip_wrenches(self, wrenches: np.ndarray) -> np.ndarray:
        """Per arm ``(n_arms, 6)``: the wrench its tip applies to its load (0 if it holds none)."""
        out = np.zeros((len(self.tree.tips), 6))
        for grasp, wrench in zip(self.grasps, wrenches, strict=True):
            out[grasp.arm] += wrench
        return out

    def contact_forces(self, q: object, qd: object, tau: object) -> np.ndarray:
        """Ground force on every wheel ``(3, n_wheels)`` (N) of the closed chain, arm order.

        Rows as :meth:`NumericModel.contact_forces`: components along ``R_z(heading) x``,
        ``R_z(heading) y`` and world z of the ground's force on the wheel. From the KKT
        solution of :meth:`forward_dynamics` (``qdd`` and the minimum-norm grasp
        wrenches) and each wheel arm's Newton-Euler with its tip wrench. Components that a
        self-stress changes (:meth:`contact_force_self_stresses`; for the two-wheeled cart
        the individual lateral forces, not their sum) are indeterminate and take the
        value of the minimum-norm ``lambda``.
        """
        q_, qd_ = self._positions(q), self._split(qd, "qd")
        qdd, _, wrenches = self._kkt(q_, qd_, tau)  # consistent with the tree's elements
        return self.tree.contact_forces_for_motion(q_, qd_, qdd, tau, self._tip_wrenches(wrenches))

    def pseudo_joint_torques(self, q: object, qd: object, tau: object) -> np.ndarray:
        """Torque (force) each pseudo joint must carry to stay at zero (pseudo-joint order).

        Inverse dynamics of the tree with the pseudo joints released (their motion type,
        no spring, damper or constant torque) under the KKT motion (pseudo rates and
        accelerations zero) and the minimum-norm grasp wrenches, less the force elements'
        generalized forces there. Entries a self-stress changes take the minimum-norm
        value.
        """
        topology = self.topology
        if not topology.pseudo_dofs:
            return np.zeros(0)
        free = self._released_tree()
        q_, qd_ = self._positions(q), self._split(qd, "qd")
        qdd, _, wrenches = self._kkt(q_, qd_, tau)
        state = list(topology.state_dofs)
        q_t, qd_t, qdd_t = np.zeros(free.nq), np.zeros(free.nv), np.zeros(free.nv)
        q_t[state], q_t[free.nv :] = q_[: self.nv], q_[self.nv :]
        qd_t[state], qdd_t[state] = qd_, qdd
        needed = free.inverse_dynamics(q_t, qd_t, qdd_t, self._tip_wrenches(wrenches))
        needed = needed - free.element_forces(q_t, qd_t, tau)
        return needed[list(topology.pseudo_dofs)]

    def pseudo_torque_self_stresses(self, q: object) -> np.ndarray:
        """How each unit self-stress changes :meth:`pseudo_joint_torques`: (n_self, n_pseudo)."""
        topology = self.topology
        q_ = self._positions(q)
        basis = self.self_stresses(q_)
        n_self = basis.shape[1] if basis.size else 0
        out = np.zeros((n_self, len(topology.pseudo_dofs)))
        if not topology.pseudo_dofs:
            return out
        free = self._released_tree()
        q_t = np.zeros(free.nq)
        q_t[list(topology.state_dofs)], q_t[free.nv :] = q_[: self.nv], q_[self.nv :]
        zero = np.zeros(free.nv)
        for k in range(n_self):
            tips = self._tip_wrenches(basis[:, k].reshape(-1, 6))
            f_ext = free._tip_forces(q_t, tips)
            torques = free._rnea_wrenches(q_t, zero, zero, f_ext, inertial=False)[0]
            out[k] = torques[list(topology.pseudo_dofs)]
        return out

    def _released_tree(self) -> NumericModel:
        """The tree with every pseudo joint a free joint of its motion type (cached)."""
        if self._released is None:
            arms = tuple(
                replace(
                    arm,
                    links=tuple(
                        replace(
                            link,
                            joint=replace(
                                link.joint,
                                kind=link.joint.motion,
                                stiffness=(0.0,),
                                rest=(0.0,),
                                damping=(0.0,),
                                torque=(0.0,),
                            ),
                        )
                        if link.joint.kind == "pseudo"
                        else link
                        for link in arm.links
                    ),
                )
                for arm in self.topology.arms
            )
            self._released = NumericModel(replace(self.topology, arms=arms), self.tree.params)
        return self._released

    def base_wrenches(self, q: object, qd: object, tau: object) -> np.ndarray:
        """Per arm ``(6, n_arms)``: the wrench its base passes to its first link.

        As :meth:`NumericModel.base_wrenches_for_motion`, for the KKT motion and the
        minimum-norm grasp wrenches (entries a self-stress changes, see
        :meth:`base_wrench_self_stresses`, take the minimum-norm value).
        """
        q_, qd_ = self._positions(q), self._split(qd, "qd")
        qdd, _, wrenches = self._kkt(q_, qd_, tau)
        return self.tree.base_wrenches_for_motion(q_, qd_, qdd, tau, self._tip_wrenches(wrenches))

    def base_wrench_self_stresses(self, q: object) -> np.ndarray:
        """How each unit self-stress changes :meth:`base_wrenches`: ``(n_self, 6, n_arms)``."""
        q_ = self._positions(q)
        basis = self.self_stresses(q_)
        zero = np.zeros(self.nv)
        out = np.zeros((basis.shape[1] if basis.size else 0, 6, len(self.tree.tips)))
        for k in range(out.shape[0]):
            tips = self._tip_wrenches(basis[:, k].reshape(-1, 6))
            f_ext = self.tree._tip_forces(q_, tips)
            forces = self.tree._rnea_wrenches(q_, zero, zero, f_ext, inertial=False)[1]
            out[k] = self.tree._base_rows(q_, forces)
        return out

    def contact_force_self_stresses(self, q: object) -> np.ndarray:
        """How each self-stress changes the contact forces: ``(n_self, 3, n_wheels)`` (N).

        Entry k is the change of :meth:`contact_forces` (same rows) when the grasp
        wrenches change by the unit self-stress ``self_stresses(q)[:, k]`` (which changes
        no motion): a statics pass over the arms with only the tip wrenches. A linear
        combination ``c`` of the contact forces is determinate iff ``c`` is orthogonal to
        every entry.
        """
        q_ = self._positions(q)
        basis = self.self_stresses(q_)
        zero = np.zeros(self.nv)
        out = np.zeros((basis.shape[1] if basis.size else 0, 3, self.tree.n_wheels))
        for k in range(out.shape[0]):
            tips = self._tip_wrenches(basis[:, k].reshape(-1, 6))
            f_ext = self.tree._tip_forces(q_, tips)
            forces = self.tree._rnea_wrenches(q_, zero, zero, f_ext, inertial=False)[1]
            out[k] = self.tree._contact_rows(q_, forces)
        return out

    def _on_load_forces_moved(
        self, q: np.ndarray, qd: np.ndarray, tau: object, wrenches: np.ndarray
    ) -> np.ndarray:
        """Wrenches with force elements on a load taken off its first grasp's wrench.

        NumericModel applies a force element's force on a load point through the carrier
        arm (the load rides on that tip), so the solve's first-grasp wrench carries it;
        the physical wrench of that tip on the load is the rest (statics about the tip).
        """
        on_load = {load.name: i for i, load in enumerate(self.topology.loads)}
        if not any(end.body in on_load for e in self.topology.forces for end in e.ends):
            return wrenches
        out = wrenches.copy()
        tips = self.tree.tip_poses(q)
        for element, (_, points, forces) in zip(
            self.topology.forces, self.tree.element_point_forces(q, qd, tau), strict=True
        ):
            for end, p, f in zip(element.ends, points, forces, strict=True):
                if end.body in on_load:
                    g = self.loads[on_load[end.body]].grasps[0]
                    p_tip = tips[self.grasps[g].arm][1]
                    out[g] -= np.concatenate([np.cross(p - p_tip, f), f])
        return out

    def forward_dynamics_welded(
        self, q: object, qd: object, tau: object
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """As :meth:`forward_dynamics`, with each load welded to its first grasp's tip.

        The loads are eliminated (``V_c = X_1^-1 J_1 qd``) and the minimum norm is taken
        over the wrenches of the *further* grasps only; the first grasp's wrench then
        follows from the load's Newton-Euler equations. This is the convention of a tree
        model that carries the load on the first arm and closes the other grasps with
        loop constraints (Pinocchio's ``constraintDynamics``). ``qdd`` and ``alpha_c`` are
        the same as :meth:`forward_dynamics`'s; the wrenches agree whenever ``G`` has
        full row rank.
        """
        q_, qd_ = self._positions(q), self._split(qd, "qd")
        tips, jac = self._tip_kinematics(q_)
        loads = self._load_poses(tips)
        sel = self._selections(tips)
        gamma = self.constraint_bias(q_, qd_)
        m_c = self.load_mass_matrix(q_)
        b_c = self.load_bias_forces(q_, qd_)
        # a_c = E qdd + e per load, from its first grasp's constraint
        e_map = np.zeros((self.n_load_coords, self.nv))
        e_off = np.zeros(self.n_load_coords)
        lever = [tips[g.arm][1] - loads[g.load][2] for g in self.grasps]  # r_i, m
        x_inv = [transport(-r) for r in lever]  # X_i^-1
        for k, load in enumerate(self.loads):
            first = load.grasps[0]
            rows = slice(6 * k, 6 * k + 6)
            e_map[rows] = x_inv[first] @ jac[self.grasps[first].arm]
            e_off[rows] = x_inv[first] @ gamma[self.grasp_rows[first]]  # first: rigid
        further = [i for load in self.loads for i in load.grasps[1:]]
        a_mat = np.zeros((self.n_closure, self.nv))
        a_gamma = np.zeros(self.n_closure)
        for i in further:
            grasp, p, out = self.grasps[i], sel[i], self.closure_rows[i]
            x_i = transport(lever[i])
            rows = slice(6 * grasp.load, 6 * grasp.load + 6)
            a_mat[out] = p @ (jac[grasp.arm] - x_i @ e_map[rows])
            a_gamma[out] = gamma[self.grasp_rows[i]] - p @ x_i @ e_off[rows]
        m = self.tree.mass_matrix(q_) + e_map.T @ m_c @ e_map
        f = self.tree.joint_forces(q_, qd_, tau) - self.tree.bias_forces(q_, qd_)
        f = f - e_map.T @ (m_c @ e_off + b_c)
        qdd, mu = _solve_constrained(m, f, a_mat, a_gamma, self.rcond)
        alpha = e_map @ qdd + e_off
        wrenches = np.zeros((len(self.grasps), 6))
        for i in further:
            wrenches[i] = sel[i].T @ mu[self.closure_rows[i]]
        for k, load in enumerate(self.loads):
            rows = slice(6 * k, 6 * k + 6)
            net = m_c[rows, rows] @ alpha[rows] + b_c[rows]  # = sum_i X_i^T lambda_i
            for i in load.grasps[1:]:
                net = net - transport(lever[i]).T @ wrenches[i]
            wrenches[load.grasps[0]] = x_inv[load.grasps[0]].T @ net
        return qdd, alpha.reshape(-1, 6), self._on_load_forces_moved(q_, qd_, tau, wrenches)

    # ------------------------------------------------------------------ energy

    def energy(self, q: object, qd: object) -> tuple[float, float]:
        """``(kinetic, potential)`` (J) of the arms (as NumericModel) plus the loads.

        A load's kinetic energy is ``1/2 omega^T I_W omega + 1/2 m |v_com|^2`` with its
        twist from its first grasp, its potential ``-m g . p_com``.
        """
        kinetic, potential = self.tree.energy(q, qd)
        tips = self.tree.tip_poses(q)
        twists = self._load_twists(tips, self.tree.tip_velocities(q, qd))
        for load, (r_wl, _, p_com), v_c in zip(
            self.loads, self._load_poses(tips), twists, strict=True
        ):
            omega, v = v_c[:3], v_c[3:]
            kinetic += 0.5 * float(omega @ r_wl @ load.inertia @ r_wl.T @ omega)
            kinetic += 0.5 * load.mass * float(v @ v)
            potential -= load.mass * float(self.tree.gravity @ p_com)
        return kinetic, potential
