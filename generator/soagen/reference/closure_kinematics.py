"""The closed-chain reference's constraints, closure and assembly.

Job: the grasps' velocity constraints ``G [qd; V_c] = 0`` (Jacobian ``G``, its selection
``S`` by grasp type, the velocity-product term ``gamma``, rank and self-stresses), the
position-level closure residual of the further grasps and its exact Jacobian over all of
``q``, the load-eliminated velocity constraint ``A qd = 0`` and the assembly of a
consistent state (damped Gauss-Newton, :func:`soagen.numerics.damped_gauss_newton`).

Units: constraint rows of ``[omega; v]`` (rad/s, m/s; accelerations rad/s^2, m/s^2), the
closure residual in rad (rotation vector, tip axes; hinge-axis products, 1) and m (world);
everything else in world axes. ``q`` has ``nq`` entries (the rolling contacts' (x, y)
included), ``qd`` ``nv``. The model and the grasp types:
:mod:`soagen.reference.numeric_closure`.
"""

from __future__ import annotations

import math

import numpy as np

from soagen.numerics import damped_gauss_newton
from soagen.reference.grasps import ClosureLoads
from soagen.reference.spatial_np import right_jacobian_inverse, skew, so3_log, transport

__all__ = ["AssemblyError", "ClosureKinematics", "svd_rank"]


def svd_rank(a: np.ndarray, rcond: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Full SVD ``a = u diag(s) vt`` and the numerical rank at relative cut-off ``rcond``."""
    u, s, vt = np.linalg.svd(a, full_matrices=True)
    rank = int(np.sum(s > rcond * s[0])) if s.size and s[0] > 0.0 else 0
    return u, s, vt, rank


class AssemblyError(RuntimeError):
    """No start assembled the closure (see :meth:`ClosureKinematics.assemble`)."""


class ClosureKinematics(ClosureLoads):
    """Constraints, closure and assembly of the closed chain (see the module doc)."""

    # ------------------------------------------------------------------ constraints

    def _selections(self, tips: list[tuple[np.ndarray, np.ndarray]]) -> list[np.ndarray]:
        """``P_i`` of every grasp (see :meth:`constraint_selection`)."""
        loads = self._load_poses(tips)
        return [grasp.selection(loads[grasp.load][0]) for grasp in self.grasps]

    def grasp_selections(self, q: object) -> list[np.ndarray]:
        """``P_i`` (``n_i x 6``) per grasp: its constraint rows of ``[omega; v]`` (world).

        Identity (rigid), ``[0, 1]`` (ball), ``[b_x^T, 0; b_y^T, 0; 0, 1]`` (revolute, with
        the grasp frame's x and y axes in world axes). The rows are orthonormal.
        """
        return self._selections(self.tree.tip_poses(q))

    def constraint_selection(self, q: object) -> np.ndarray:
        """``S = blockdiag(P_i)`` (n_constraints x 6 n_grasps).

        ``G = S G_6`` (``G_6``: every grasp rigid); multipliers ``lambda`` map to the
        6-vector grasp wrenches ``S^T lambda``, and ``S S^T = 1``.
        """
        s = np.zeros((self.n_constraints, 6 * len(self.grasps)))
        for i, p in enumerate(self.grasp_selections(q)):
            s[self.grasp_rows[i], 6 * i : 6 * i + 6] = p
        return s

    def constraint_jacobian(self, q: object) -> np.ndarray:
        """``G = [G_q, G_c]`` (n_constraints x (nv + 6 n_loads)) acting on ``[qd; V_c]``.

        Rows of grasp ``i`` (``grasp_rows[i]``): ``P_i (J_i qd - X_i V_c)``, the kept rows of
        the tip twist minus the load twist at the tip point, ``[omega; v]`` in world axes
        (rad/s, m/s).
        """
        tips, jac = self._tip_kinematics(q)
        loads = self._load_poses(tips)
        g = np.zeros((self.n_constraints, self.nv + self.n_load_coords))
        for i, (grasp, p) in enumerate(zip(self.grasps, self._selections(tips), strict=True)):
            rows = self.grasp_rows[i]
            g[rows, : self.nv] = p @ jac[grasp.arm]
            cols = slice(self.nv + 6 * grasp.load, self.nv + 6 * grasp.load + 6)
            g[rows, cols] = -p @ transport(tips[grasp.arm][1] - loads[grasp.load][2])
        return g

    def constraint_bias(self, q: object, qd: object) -> np.ndarray:
        """``gamma = Gdot [qd; V_c]`` (n_constraints), with ``V_c`` from the first grasps.

        Per grasp ``P_i (Jdot_i qd - [0; omega_c x (v_Ti - v_c)])`` (rad/s^2, m/s^2), plus
        for a revolute grasp ``(omega_c x b_j) . (omega_Ti - omega_c)`` on its rows
        ``b_j``, so that the acceleration constraint reads ``G [qdd; a_c] + gamma = 0``.
        """
        tips = self.tree.tip_poses(q)
        twists = self.tree.tip_velocities(q, qd)
        jdot_qd = self.tree.tip_bias_accelerations(q, qd)
        v_c = self._load_twists(tips, twists)
        gamma = np.zeros(self.n_constraints)
        for i, (grasp, p) in enumerate(zip(self.grasps, self._selections(tips), strict=True)):
            omega_c, v_com = v_c[grasp.load, :3], v_c[grasp.load, 3:]
            full = jdot_qd[grasp.arm].copy()
            full[3:] -= np.cross(omega_c, twists[grasp.arm, 3:] - v_com)
            rows = p @ full
            if grasp.kind == "revolute":  # d/dt b_j = omega_c x b_j
                rows[:2] += np.cross(omega_c, p[:2, :3]) @ (twists[grasp.arm, :3] - omega_c)
            gamma[self.grasp_rows[i]] = rows
        return gamma

    def constraint_rank(self, q: object) -> int:
        """Numerical rank of ``G`` at the relative cut-off ``rcond``."""
        g = self.constraint_jacobian(q)
        return svd_rank(g, self.rcond)[3] if g.size else 0

    def self_stresses(self, q: object) -> np.ndarray:
        """Orthonormal basis (6 n_grasps x (n_constraints - rank)) of the self-stresses.

        Each column is a set of 6-vector grasp wrenches ``S^T u``, ``u`` in ``null(G^T)``,
        that loads neither the joints nor the loads (an internal squeeze of a redundant
        closure), transmissible by every grasp's type; empty when ``G`` has full row rank.
        """
        g = self.constraint_jacobian(q)
        if not g.size:
            return np.zeros((0, 0))
        u, _, _, rank = svd_rank(g, self.rcond)
        return self.constraint_selection(q).T @ u[:, rank:]

    def acceleration_residual(
        self, q: object, qd: object, qdd: object, load_accelerations: object
    ) -> np.ndarray:
        """``G [qdd; a_c] + gamma`` (n_constraints; rad/s^2, m/s^2): zero on the dynamics."""
        a = np.concatenate(
            [self._split(qdd, "qdd"), np.asarray(load_accelerations, dtype=float).reshape(-1)]
        )
        return self.constraint_jacobian(q) @ a + self.constraint_bias(q, qd)

    # ------------------------------------------------------------------ closure

    def closure_residual(self, q: object) -> np.ndarray:
        """Position-level closure error (n_closure: ``closure_rows[i]`` per further grasp).

        With the load pose from its first grasp, grasp ``i``'s desired tip pose is
        ``R_des = R_WL R_LTi``, ``p_des = p_WL + R_WL p_LTi``; the residual is

        * rigid: ``[log(R_WTi^T R_des)^vee (rad, tip-i axes); p_Ti - p_des (m, world)]``;
        * ball: ``p_Ti - p_des``;
        * revolute: ``[b_x . z_Ti; b_y . z_Ti; p_Ti - p_des]`` with ``b_x, b_y`` the first
          two columns of ``R_des`` (the grasp frame's x, y) and ``z_Ti`` the tip frame's z
          axis, in world axes (zero when the hinge axes are aligned, or anti-aligned).
        """
        return self._closure(q, jacobian=False)[0]

    def closure_jacobian(self, q: object) -> np.ndarray:
        """Exact ``d closure_residual / dq`` (n_closure x nq), including ``J_r^-1`` of the log.

        Over all of q: with rolling arms the contacts' (x, y) columns too, from the tree's
        configuration Jacobian :meth:`NumericModel.tip_pose_jacobian`.
        """
        return self._closure(q, jacobian=True)[1]

    def _closure(self, q: object, jacobian: bool) -> tuple[np.ndarray, np.ndarray]:
        tips = self.tree.tip_poses(q)
        nq = self.nq
        jac = self.tree.tip_pose_jacobian(q).reshape(len(tips), 6, nq) if jacobian else None
        loads = self._load_poses(tips)
        res = np.zeros(self.n_closure)
        d_res = np.zeros((self.n_closure, nq))
        for load, (r_wl, p_wl, _) in zip(self.loads, loads, strict=True):
            first = self.grasps[load.grasps[0]]
            p_1 = tips[first.arm][1]
            for i in load.grasps[1:]:
                grasp = self.grasps[i]
                rows = self.closure_rows[i]
                ang, lin = slice(rows.start, rows.stop - 3), slice(rows.stop - 3, rows.stop)
                r_i, p_i = tips[grasp.arm]
                r_des, p_des = r_wl @ grasp.rotation, p_wl + r_wl @ grasp.position
                res[lin] = p_i - p_des
                if grasp.kind == "rigid":
                    phi = so3_log(r_i.T @ r_des)
                    res[ang] = phi
                elif grasp.kind == "revolute":
                    res[ang] = r_des[:, :2].T @ r_i[:, 2]
                if jac is None:
                    continue
                j_1, j_i = jac[first.arm], jac[grasp.arm]
                d_res[lin] = j_i[3:] - j_1[3:] + skew(p_des - p_1) @ j_1[:3]
                if grasp.kind == "rigid":
                    d_res[ang] = right_jacobian_inverse(phi) @ r_des.T @ (j_1[:3] - j_i[:3])
                elif grasp.kind == "revolute":
                    # d/dt (b_j . z_i) = (b_j x z_i) . (omega_L - omega_Ti), omega_L = omega_T1
                    axes = np.cross(r_des[:, :2].T, r_i[:, 2])
                    d_res[ang] = axes @ (j_1[:3] - j_i[:3])
        return res, d_res

    def velocity_constraint(self, q: object) -> np.ndarray:
        """Load-eliminated velocity constraint ``A`` (n_closure x nv): ``A qd = 0``.

        Rows of a further grasp ``i`` (``closure_rows[i]``): ``P_i`` times its tip twist
        minus the first grasp's tip twist transported to tip ``i`` (``[omega; v]``, world).
        """
        tips, jac = self._tip_kinematics(q)
        sel = self._selections(tips)
        out = np.zeros((self.n_closure, self.nv))
        for load in self.loads:
            first = self.grasps[load.grasps[0]]
            for i in load.grasps[1:]:
                grasp = self.grasps[i]
                x = transport(tips[grasp.arm][1] - tips[first.arm][1])
                out[self.closure_rows[i]] = sel[i] @ (jac[grasp.arm] - x @ jac[first.arm])
        return out

    def project_consistent(
        self,
        q0: object,
        qd0: object | None = None,
        tol: float = 1e-13,
        max_iter: int = 50,
        restarts: int = 12,
    ) -> tuple[np.ndarray, np.ndarray]:
        """A consistent state near ``(q0, qd0)``.

        ``q``: :meth:`assemble` (damped Gauss-Newton from ``q0``, then from seeded
        perturbations of it) until ``max |closure_residual| <= tol``; ``qd``: the
        orthogonal projection of ``qd0`` (zero if None) onto ``null(A)``,
        :meth:`velocity_constraint`. Raises :class:`AssemblyError` (a ``RuntimeError``)
        if no start assembles. ``q0`` has all ``nq`` entries: the steps move the rolling
        contacts' (x, y) as well as the joints; ``qd0`` the ``nv`` joint rates.
        """
        q = self.assemble(q0, tol, max_iter, restarts)
        qd = np.zeros(self.nv) if qd0 is None else self._split(qd0, "qd0").copy()
        a_mat = self.velocity_constraint(q)
        if a_mat.size:
            qd = qd - self._pinv(a_mat) @ (a_mat @ qd)
        return q, qd

    def assemble(
        self, q0: object, tol: float = 1e-13, max_iter: int = 50, restarts: int = 12
    ) -> np.ndarray:
        """Joint positions near ``q0`` with ``max |closure_residual| <= tol``.

        Globalised Gauss-Newton: the minimum-norm step (pseudo-inverse of the exact
        :meth:`closure_jacobian` at ``rcond``) with a backtracking line search on
        ``|r|^2``; where no step length decreases it, a Levenberg-Marquardt step with a
        growing damping. Near a closed pose the full step is taken, so convergence is
        quadratic (overconstrained, rank-deficient loops such as a Bricard linkage
        included). If ``q0`` does not assemble in ``max_iter`` iterations, up to
        ``restarts`` further starts ``q0 + delta`` are tried (seeded, ``delta`` growing
        from 0.05 to 0.6 per coordinate); if none does, :class:`AssemblyError`.
        """
        start = self._positions(q0, "q0").copy()
        best = (math.inf, start)
        rng = np.random.default_rng(0)
        for attempt in range(restarts + 1):
            scale = 0.05 + 0.55 * (attempt - 1) / max(1, restarts - 1) if attempt else 0.0
            q = start + scale * rng.uniform(-1.0, 1.0, start.size)
            q, worst = damped_gauss_newton(
                self.closure_residual,
                lambda x: self._closure(x, jacobian=True),
                q,
                tol,
                max_iter,
                lambda a, r: self._pinv(a) @ r,
            )
            if worst <= tol:
                return q
            best = min(best, (worst, q), key=lambda b: b[0])
        raise AssemblyError(
            f"the closure could not be assembled near the given pose: damped Newton from "
            f"{restarts + 1} starts left a residual of {best[0]:.3g} (tolerance {tol:g})"
        )

    def _pinv(self, a: np.ndarray) -> np.ndarray:
        """Pseudo-inverse with the relative cut-off ``rcond``."""
        u, s, vt, rank = svd_rank(a, self.rcond)
        return vt[:rank].T @ ((u[:, :rank].T) / s[:rank, None])
