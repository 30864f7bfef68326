"""Reduced-order (null-space / SVD) closed-chain dynamics: paper 000, section III.A.

A numerical alternative (numpy only) to :class:`soagen.reference.numeric_closure.ClosedChainNumeric`
for cooperating arms whose tips cannot move in all six directions (kinematically
deficient arms, or arms at a singular configuration). It reuses the reference's
kinematics and load quantities (:class:`~soagen.reference.numeric.NumericModel` and
:class:`~soagen.reference.numeric_closure.ClosedChainNumeric`), so a comparison of the two tests
the *method*, not the kinematics.

Reduced tip space (paper eqs. 11-13)
------------------------------------
For the tip Jacobian ``J_i`` (6 x n_i; rows ``[omega; v_tip]``, world axes, rad/s and m/s
per unit joint rate) of arm ``i``, take the thin SVD ``J_i = U S V^T`` and keep the
``r_i`` left singular vectors whose singular values exceed ``sv_tol * s_max``:

    ``R_i = U[:, :r_i]^T``  (r_i x 6, orthonormal rows),

a basis of ``range(J_i)``, the tip twists arm ``i`` can produce (the paper's
``R = N(N(J^T)^T)^T``: the orthogonal complement of ``null(J^T)``). Then
``J_r,i = R_i J_i`` (r_i x n_i, full row rank), ``J_i = R_i^T J_r,i`` up to the dropped
singular values, and the reduced operational-space inertia

    ``Lambda_r,i = J_r,i M_i^-1 J_r,i^T``  (r_i x r_i, symmetric positive definite)

is invertible, where ``Lambda = J M^-1 J^T`` (the paper's step 3) is singular for a
deficient arm. The threshold is *relative* to the arm's largest singular value and
therefore depends on the units of the Jacobian's rows (rad/s against m/s); the default
``1e-9`` keeps every direction except numerically exact rank losses.

Constrained dynamics (the six steps with the load as a body)
------------------------------------------------------------
Every load ``k`` is a free rigid body as in ``ClosedChainNumeric`` (twist ``V_c``,
acceleration ``a_c = [domega/dt; a_com]``, world axes, at the COM; mass matrix ``M_c``,
bias ``b_c``). Grasp ``i`` (arm ``i``, load ``k``) is replaced by its **reduced**
constraint

    ``R_i (J_i qd - X_i V_c) = 0``  ->  ``R_i (J_i qdd + gamma_i - X_i a_c) = 0``,

``X_i`` the twist transport from the COM to the tip point and ``gamma_i`` the
velocity-product term (``ClosedChainNumeric.constraint_bias``). Its dual: the tip applies
to the load only wrenches in its reachable directions, ``lambda_i = R_i^T f_r,i``
(``[torque; force]``, N m and N, world axes, moment about the tip point). With
``B_i = R_i X_i`` (r_i x 6) and the arms' mass matrices block diagonal (fixed bases):

1. free accelerations ``qdd_f,i = M_i^-1 (T_i - C_i)``;
2. free tip accelerations, reduced: ``a_r,i = R_i (J_i qdd_f,i + gamma_i)`` (rad/s^2, m/s^2);
3. reduced inertias ``Lambda_r,i`` (kg, kg m, kg m^2 mixed: operational-space units);
4. the load: ``K_k a_c = sum_i B_i^T Lambda_r,i^-1 a_r,i - b_c`` with the effective load
   inertia ``K_k = M_c + sum_i B_i^T Lambda_r,i^-1 B_i``, then the constraint forces
   ``f_r,i = Lambda_r,i^-1 (a_r,i - B_i a_c)``;
5. ``qdd_e,i = -M_i^-1 J_r,i^T f_r,i``;
6. ``qdd = qdd_f + qdd_e``.

With ``r_i = 6`` for every grasp this is exactly the full six-step method (``R_i`` is
then orthogonal and drops out), i.e. the KKT solution of ``ClosedChainNumeric``. The paper
eliminates the load (``A V_t = V_c``, ``A_r = A R``); keeping it as a body (step 4) is the
same algebra and also handles loads with mass and several grasps. Directions of a load
that have no inertia *and* are not reached by any arm (``K_k`` singular: a massless load
held only by deficient arms) carry no force and have an indeterminate acceleration; that
component of ``a_c`` is returned as zero (minimum norm).

What the method assumes (and when it is exact)
----------------------------------------------
The reduced constraint keeps ``r_i`` of the six rows of grasp ``i``: it **drops** the
constraint directions ``N_i^T (J_i qdd + gamma_i - X_i a_c) = 0`` (``N_i`` an orthonormal
basis of ``null(J_i^T)``), along which a welded tip would transmit a wrench *without any
joint torque* (the wrench is carried by the structure, ``J_i^T N_i = 0``). The reduced
model is therefore the true mechanism **only if** the true grasp wrenches have no
component along ``N_i`` (equivalently: the dropped rows are satisfied automatically by
the reduced solution). That holds

* for arms of full rank (``r_i = 6``): nothing is dropped (``two_arms_box``, exact to
  rounding away from singular configurations);
* for a planar system whose arms are in-plane full rank (``r_i = 3``, axes along ``z``)
  and whose loads need no out-of-plane wrench (in-plane gravity, COM in the plane of the
  tips, no ``ixz`` / ``iyz``, or massless): the dropped rows are the out-of-plane ones,
  and they carry no force;

and it **fails** whenever a dropped direction carries real force:

* two 4-DOF arms holding a bar (``two_arms_bar``, pseudo joints welded: rank 4 + 4): the
  reduced model drops 2 + 2 rows, the load gains freedoms (2 -> 6 DOF in total) and the
  structural wrist moments vanish;
* a 3-RPS platform (``three_leg_platform``, legs of rank 5): each leg's dropped row is
  the force along its base revolute axis, the load gains 3 freedoms (3 -> 6 DOF);
* the five-bar (``five_bar``): the left arm is 2R planar (rank 2 of the 3 planar
  directions), so besides the three out-of-plane rows it drops one in-plane row, the
  force along its first link's line through both joints; the pin force generally has a
  component along it and the reduced model has 3 DOF instead of 2.

Near a singular configuration (``s_min / s_max`` just above ``sv_tol``) the method keeps
all six rows, but ``Lambda`` has condition ``(s_max / s_min)^2`` and the agreement with
the KKT solution degrades accordingly (measured on ``two_arms_box``, |qdd| = 140
rad/s^2: ~1e-12 relative at ``s_min / s_max = 4e-5``, 2e-4 rad/s^2 at 4e-8, 3e-2 at
4e-9). When ``s_min`` crosses the threshold the row is dropped and ``qdd`` jumps (there
by 75 rad/s^2), because the mechanism changes: a welded tip at a singular configuration
still transmits force along the direction it cannot move in; the reduced model does not.

The basis ``R_i`` itself is not unique (sign and, for equal singular values, rotation of
the singular vectors) and jumps between nearby states; everything computed from it
depends only on ``R_i^T R_i`` (the projector onto ``range(J_i)``) and
``R_i^T Lambda_r,i^-1 R_i``, which are invariant under ``R_i -> Q R_i`` (``Q``
orthogonal) and continuous while the rank is constant. In floating point the SVD basis
is also the better one: with it ``Lambda_r = S_r V_r^T M^-1 V_r S_r`` is graded, and a
rotated basis ``Q R_i`` reproduces the dynamics only to about
``1e-14 (s_max / s_min)^2`` (measured). These are the paper's objections to SVD-based
methods, quantified in ``tests/reference/test_reduced_order.py``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from soagen.model.topology import Topology
from soagen.reference.numeric_closure import ClosedChainNumeric

__all__ = ["DEFAULT_SV_TOL", "ArmRank", "ReducedOrderModel"]

DEFAULT_SV_TOL = 1e-9
"""Relative singular-value threshold of the tip Jacobians (see the module doc)."""

_RANGE_RCOND = 1e-10
"""Relative cut-off for the range of the effective load inertia's generators."""


@dataclass(frozen=True)
class ArmRank:
    """Rank profile of one arm's tip Jacobian at a configuration.

    ``singular_values`` (descending; units mix rad/s and m/s per joint rate) of the 6 x n
    tip Jacobian, ``rank`` how many exceed ``threshold = sv_tol * s_max``, and ``basis``
    the reduced-coordinate matrix ``R`` (rank x 6, orthonormal rows, world axes).
    """

    arm: str
    rank: int
    singular_values: np.ndarray
    threshold: float
    basis: np.ndarray

    @property
    def projector(self) -> np.ndarray:
        """``R^T R`` (6 x 6): orthogonal projector onto the reachable tip twists."""
        return self.basis.T @ self.basis


class ReducedOrderModel:
    """Reduced-order (SVD) forward dynamics of a :class:`Topology` with loads.

    ``params`` overrides parameter defaults as in :class:`~soagen.reference.numeric.NumericModel`;
    ``sv_tol`` is the relative singular-value threshold of the tip Jacobians. Coordinates
    and conventions are those of :class:`~soagen.reference.numeric_closure.ClosedChainNumeric`
    (``self.closure``): ``q``, ``qd`` (nv, pseudo joints welded), load accelerations
    ``[domega/dt; a_com]`` per load (world, COM), grasp wrenches ``[torque; force]`` per
    grasp at the tip point (world), applied by the tip to the load. Every grasp must be
    rigid (``ValueError`` otherwise), and the arms are on fixed bases, so ``M`` is block
    diagonal over the arms.
    """

    def __init__(
        self,
        topology: Topology,
        params: Mapping[str, float] | None = None,
        sv_tol: float = DEFAULT_SV_TOL,
    ) -> None:
        other = [
            f"{load.name}/{grasp.arm}: {grasp.kind}"
            for load in topology.loads
            for grasp in load.grasps
            if getattr(grasp, "kind", "rigid") != "rigid"
        ]
        if other:
            raise ValueError(
                f"the reduced-order model welds every grasp (6 rows); not rigid: {other}"
            )
        self.closure = ClosedChainNumeric(topology, params)
        self.tree = self.closure.tree
        self.sv_tol = float(sv_tol)
        self.nv: int = self.tree.nv
        self.arm_names: tuple[str, ...] = tuple(a.name for a in self.tree.topology.arms)
        dofs: list[list[int]] = [[] for _ in self.arm_names]
        for body in self.tree.bodies:
            dofs[body.arm].extend(range(body.dofs.start, body.dofs.stop))
        self.arm_dofs: tuple[slice, ...] = tuple(
            slice(d[0], d[-1] + 1) if d else slice(0, 0) for d in dofs
        )

    # ------------------------------------------------------------------ reduced tip space

    def _arm_rank(self, a: int, jac: np.ndarray) -> ArmRank:
        """SVD rank profile of arm ``a``'s 6 x n_a tip Jacobian ``jac``."""
        if jac.shape[1] == 0:
            return ArmRank(self.arm_names[a], 0, np.zeros(0), 0.0, np.zeros((0, 6)))
        u, s, _ = np.linalg.svd(jac, full_matrices=False)
        threshold = self.sv_tol * float(s[0])
        rank = int(np.sum(s > threshold)) if s[0] > 0.0 else 0
        return ArmRank(self.arm_names[a], rank, s, threshold, u[:, :rank].T.copy())

    def rank_profile(self, q: object) -> tuple[ArmRank, ...]:
        """Per arm (topology order): rank, singular values and basis ``R`` at ``q``."""
        q_ = self.closure._split(q, "q")
        jac = self.tree.tip_jacobian(q_).reshape(len(self.arm_names), 6, self.nv)
        return tuple(
            self._arm_rank(a, jac[a][:, self.arm_dofs[a]]) for a in range(len(self.arm_names))
        )

    # ------------------------------------------------------------------ dynamics

    def forward_dynamics(
        self, q: object, qd: object, tau: object
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reduced-order constrained forward dynamics (the six steps, module doc).

        Returns ``(qdd, alpha_c, wrenches)``: joint accelerations (nv; rad/s^2 or m/s^2),
        load accelerations ``(n_loads, 6)`` ``[domega/dt; a_com]`` (world, COM) and grasp
        wrenches ``(n_grasps, 6)`` ``[torque; force]`` (N m, N; world axes, at the tip
        point, tip on load), each in the span of its arm's ``R^T``. ``(q, qd)`` should be
        consistent (``ClosedChainNumeric.project_consistent``): the load twist is taken
        from each load's first grasp.
        """
        chain = self.closure
        q_, qd_ = chain._split(q, "q"), chain._split(qd, "qd")
        nv = self.nv
        m = self.tree.mass_matrix(q_)
        f = self.tree.joint_forces(q_, qd_, tau) - self.tree.bias_forces(q_, qd_)
        g = chain.constraint_jacobian(q_)  # rows of grasp i: [J_i, -X_i]
        gamma = chain.constraint_bias(q_, qd_)
        m_c = chain.load_mass_matrix(q_)
        b_c = chain.load_bias_forces(q_, qd_)

        # step 1: free accelerations, arm by arm (M is block diagonal over the arms)
        qdd = np.zeros(nv)
        for dofs in self.arm_dofs:
            if dofs.stop > dofs.start:
                qdd[dofs] = np.linalg.solve(m[dofs, dofs], f[dofs])

        # steps 2-3 per grasp: R_i, J_r,i, M_i^-1 J_r,i^T, Lambda_r,i^-1, a_r,i, B_i
        per_grasp: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        for i, grasp in enumerate(chain.grasps):
            dofs = self.arm_dofs[grasp.arm]
            rows = slice(6 * i, 6 * i + 6)
            jac = g[rows, dofs]
            x_i = -g[rows, nv + 6 * grasp.load : nv + 6 * grasp.load + 6]
            basis = self._arm_rank(grasp.arm, jac).basis  # R_i
            j_r = basis @ jac
            y = np.linalg.solve(m[dofs, dofs], j_r.T)  # M_i^-1 J_r,i^T
            lam_inv = np.linalg.inv(j_r @ y)  # Lambda_r,i^-1
            lam_inv = 0.5 * (lam_inv + lam_inv.T)
            a_r = basis @ (jac @ qdd[dofs] + gamma[rows])
            per_grasp.append((basis, y, lam_inv, a_r, basis @ x_i))

        # step 4: each load, then the reduced constraint forces
        alpha = np.zeros((len(chain.loads), 6))
        wrenches = np.zeros((len(chain.grasps), 6))
        for k, load in enumerate(chain.loads):
            block = slice(6 * k, 6 * k + 6)
            k_mat = m_c[block, block].copy()
            rhs = -b_c[block]
            for i in load.grasps:
                _, _, lam_inv, a_r, b_i = per_grasp[i]
                k_mat += b_i.T @ lam_inv @ b_i
                rhs += b_i.T @ (lam_inv @ a_r)
            generators = [m_c[block, block]] + [per_grasp[i][4].T for i in load.grasps]
            alpha[k] = _solve_on_range(0.5 * (k_mat + k_mat.T), rhs, np.hstack(generators))
            for i in load.grasps:
                basis, y, lam_inv, a_r, b_i = per_grasp[i]
                f_r = lam_inv @ (a_r - b_i @ alpha[k])
                wrenches[i] = basis.T @ f_r
                # steps 5-6: qdd = qdd_f - M_i^-1 J_r,i^T f_r,i
                qdd[self.arm_dofs[chain.grasps[i].arm]] -= y @ f_r
        return qdd, alpha, wrenches

    def dropped_constraint_residual(
        self, q: object, qd: object, qdd: object, load_accelerations: object
    ) -> np.ndarray:
        """Per grasp ``(n_grasps, 6)``: the acceleration residual along dropped directions.

        ``(1 - R_i^T R_i)(J_i qdd + gamma_i - X_i a_c)`` (rad/s^2, m/s^2) of the full 6-row
        grasp constraint. Zero (to rounding) exactly when the reduced solution also
        satisfies the rows the method drops, i.e. when it is the true closed-chain motion.
        """
        res = self.closure.acceleration_residual(q, qd, qdd, load_accelerations)
        out = res.reshape(-1, 6).copy()
        profile = self.rank_profile(q)
        for i, grasp in enumerate(self.closure.grasps):
            out[i] -= profile[grasp.arm].projector @ out[i]
        return out


def _solve_on_range(k_mat: np.ndarray, rhs: np.ndarray, generators: np.ndarray) -> np.ndarray:
    """Minimum-norm solution of the symmetric PSD system ``K a = rhs``.

    ``range(K)`` is spanned by the columns of ``generators`` (the load inertia and every
    grasp's ``B_i^T``); these are well scaled, unlike ``K`` whose eigenvalues grow like
    ``1 / s_min^2`` near a singular arm, so the range is found from them (relative cut-off
    ``_RANGE_RCOND``) and ``K`` is solved on it. Components outside it are zero.
    """
    u, s, _ = np.linalg.svd(generators, full_matrices=True)
    rank = int(np.sum(s > _RANGE_RCOND * s[0])) if s.size and s[0] > 0.0 else 0
    if rank == k_mat.shape[0]:
        return np.linalg.solve(k_mat, rhs)
    w = u[:, :rank]
    return w @ np.linalg.solve(w.T @ k_mat @ w, w.T @ rhs)
