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
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from soagen.model.expressions import Scalar, evaluate_float
from soagen.model.topology import Topology
from soagen.numerics import damped_gauss_newton
from soagen.reference.numeric import NumericModel, rpy_matrix, skew

__all__ = ["DEFAULT_RCOND", "GRASP_ROWS", "ClosedChainNumeric", "so3_log"]

DEFAULT_RCOND = 1e-10
"""Relative singular-value cut-off of the constraint Jacobians (see the module doc)."""

GRASP_ROWS: dict[str, int] = {"rigid": 6, "ball": 3, "revolute": 5}
"""Constraint rows (velocity and closure) of a grasp of each type."""


# --------------------------------------------------------------------------- SO(3) helpers


def so3_log(r: np.ndarray) -> np.ndarray:
    """Rotation vector ``phi`` (rad) with ``expm(skew(phi)) == r``, for any angle in [0, pi]."""
    w = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])  # sin(t) a
    cos = min(1.0, max(-1.0, 0.5 * (float(np.trace(r)) - 1.0)))
    sin = float(np.linalg.norm(w))
    theta = math.atan2(sin, cos)
    if cos > -0.9:  # sin(theta) is well away from zero unless theta ~ 0, where theta/sin -> 1
        return w if sin < 1e-300 else (theta / sin) * w
    # near pi: the axis from the symmetric part (R + R^T)/2 = cos 1 + (1 - cos) a a^T
    outer = (0.5 * (r + r.T) - cos * np.eye(3)) / (1.0 - cos)
    k = int(np.argmax(np.diag(outer)))
    axis = outer[:, k] / math.sqrt(outer[k, k])
    if axis @ w < 0.0:
        axis = -axis
    return theta * axis


def _right_jacobian_inverse(phi: np.ndarray) -> np.ndarray:
    """``J_r^-1(phi)``: ``log(R exp(skew(e))) = phi + J_r^-1(phi) e + O(e^2)``."""
    theta = float(np.linalg.norm(phi))
    k = skew(phi)
    if theta < 1e-4:
        coeff = 1.0 / 12.0 + theta**2 / 720.0
    else:
        coeff = 1.0 / theta**2 - (1.0 + math.cos(theta)) / (2.0 * theta * math.sin(theta))
    return np.eye(3) + 0.5 * k + coeff * (k @ k)


def _transport(r: np.ndarray) -> np.ndarray:
    """Twist transport ``[[1, 0], [-skew(r), 1]]`` to a point displaced by ``r`` (m)."""
    x = np.eye(6)
    x[3:, :3] = -skew(r)
    return x


# --------------------------------------------------------------------------- linear algebra


def _svd_rank(a: np.ndarray, rcond: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Full SVD ``a = u diag(s) vt`` and the numerical rank at relative cut-off ``rcond``."""
    u, s, vt = np.linalg.svd(a, full_matrices=True)
    rank = int(np.sum(s > rcond * s[0])) if s.size and s[0] > 0.0 else 0
    return u, s, vt, rank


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
    u, s, vt, rank = _svd_rank(g, rcond)
    ur, sr, vr, basis = u[:, :rank], s[:rank], vt[:rank].T, vt[rank:].T
    a = vr @ (-(ur.T @ gamma) / sr)
    if rank < n:
        reduced = basis.T @ m @ basis
        reduced = 0.5 * (reduced + reduced.T)
        a = a + basis @ np.linalg.solve(reduced, basis.T @ (f - m @ a))
    lam = ur @ ((vr.T @ (f - m @ a)) / sr)
    return a, lam


# --------------------------------------------------------------------------- model data


@dataclass(frozen=True)
class _Grasp:
    """One grasp with its values evaluated: which load, which arm tip, where on the load."""

    load: int
    arm: int  # index into topology.arms (= NumericModel.tips)
    rotation: np.ndarray  # R_LT: tip frame axes in load axes
    position: np.ndarray  # p_LT: tip origin in the load frame (m)
    kind: str = "rigid"  # rigid | ball | revolute

    @property
    def n_rows(self) -> int:
        """Number of constraint rows (see :data:`GRASP_ROWS`)."""
        return GRASP_ROWS[self.kind]

    def selection(self, r_wl: np.ndarray) -> np.ndarray:
        """``P`` (n_rows x 6): this grasp's rows of ``[omega; v]`` (world), load at ``R_WL``."""
        if self.kind == "rigid":
            return np.eye(6)
        p = np.zeros((self.n_rows, 6))
        p[-3:, 3:] = np.eye(3)
        if self.kind == "revolute":
            p[:2, :3] = (r_wl @ self.rotation[:, :2]).T  # b_x, b_y of the grasp frame
        return p


@dataclass(frozen=True)
class _Load:
    """One load with its values evaluated; ``grasps`` index ``ClosedChainNumeric.grasps``."""

    name: str
    mass: float  # kg
    com: np.ndarray  # m, load frame
    inertia: np.ndarray  # kg m^2, about the COM, load axes
    grasps: tuple[int, ...]


def _floats(values: Sequence[Scalar], env: Mapping[str, float]) -> np.ndarray:
    return np.array([evaluate_float(v, env) for v in values], dtype=float)


class AssemblyError(RuntimeError):
    """No start assembled the closure (see :meth:`ClosedChainNumeric.assemble`)."""


class ClosedChainNumeric:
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

    def __init__(
        self,
        topology: Topology,
        params: Mapping[str, float] | None = None,
        rcond: float = DEFAULT_RCOND,
    ) -> None:
        self.tree = NumericModel(topology, params)
        self._released: NumericModel | None = None
        self.topology = topology
        self.rcond = rcond
        self.nv: int = self.tree.nv
        self.nq: int = self.tree.nq
        """Entries of q: the joints, then (x, y) of every rolling contact (``nq >= nv``)."""
        env = self.tree.params
        arm_index = {arm.name: a for a, arm in enumerate(topology.arms)}
        self.grasps: list[_Grasp] = []
        self.loads: list[_Load] = []
        for l_index, load in enumerate(topology.loads):
            indices = []
            for g_index, grasp in enumerate(load.grasps):
                kind = grasp.kind
                if kind not in GRASP_ROWS:
                    raise ValueError(f"load {load.name!r}: unknown grasp type {kind!r}")
                if g_index == 0 and kind != "rigid":
                    raise ValueError(f"load {load.name!r}: the first grasp must be rigid")
                indices.append(len(self.grasps))
                self.grasps.append(
                    _Grasp(
                        load=l_index,
                        arm=arm_index[grasp.arm],
                        rotation=rpy_matrix(*_floats(grasp.rpy, env)),
                        position=_floats(grasp.position, env),
                        kind=kind,
                    )
                )
            inertia = np.array([_floats(row, env) for row in load.inertia.rows()])
            self.loads.append(
                _Load(
                    name=load.name,
                    mass=evaluate_float(load.mass, env),
                    com=_floats(load.com, env),
                    inertia=inertia,
                    grasps=tuple(indices),
                )
            )
        self.n_load_coords: int = 6 * len(self.loads)
        first = {load.grasps[0] for load in self.loads}
        rows: list[slice] = []
        closure: list[slice] = []
        row = closure_row = 0
        for i, grasp in enumerate(self.grasps):
            rows.append(slice(row, row + grasp.n_rows))
            row += grasp.n_rows
            n = 0 if i in first else grasp.n_rows
            closure.append(slice(closure_row, closure_row + n))
            closure_row += n
        self.grasp_rows: tuple[slice, ...] = tuple(rows)
        self.closure_rows: tuple[slice, ...] = tuple(closure)
        self.n_constraints: int = row
        self.n_closure: int = closure_row

    # ------------------------------------------------------------------ helpers

    def _tip_kinematics(self, q: object) -> tuple[list[tuple[np.ndarray, np.ndarray]], np.ndarray]:
        """Tip poses (world ``R``, ``p``) and the stacked tip Jacobian ``(n_arms, 6, nv)``."""
        poses = self.tree.tip_poses(q)
        jac = self.tree.tip_jacobian(q).reshape(len(poses), 6, self.nv)
        return poses, jac

    def _load_poses(
        self, tips: list[tuple[np.ndarray, np.ndarray]]
    ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per load ``(R_WL, p_WL, p_com)`` (world, m) from its first grasp's tip pose."""
        out = []
        for load in self.loads:
            first = self.grasps[load.grasps[0]]
            r_t, p_t = tips[first.arm]
            r_wl = r_t @ first.rotation.T
            p_wl = p_t - r_wl @ first.position
            out.append((r_wl, p_wl, p_wl + r_wl @ load.com))
        return out

    def _load_twists(
        self, tips: list[tuple[np.ndarray, np.ndarray]], tip_twists: np.ndarray
    ) -> np.ndarray:
        """Per load ``V_c = X_1^-1 V_T1`` ``(n_loads, 6)`` from its first grasp's tip twist."""
        out = np.zeros((len(self.loads), 6))
        for k, (load, (_, _, p_com)) in enumerate(
            zip(self.loads, self._load_poses(tips), strict=True)
        ):
            first = self.grasps[load.grasps[0]]
            omega, v_tip = tip_twists[first.arm, :3], tip_twists[first.arm, 3:]
            out[k, :3] = omega
            out[k, 3:] = v_tip + np.cross(omega, p_com - tips[first.arm][1])
        return out

    def _split(self, state: object, name: str) -> np.ndarray:
        return self.tree._vector(state, name)

    def _positions(self, q: object, name: str = "q") -> np.ndarray:
        return self.tree._positions(q, name)

    # ------------------------------------------------------------------ load kinematics

    def load_poses(self, q: object) -> list[tuple[np.ndarray, np.ndarray]]:
        """World pose ``(R_WL, p_WL)`` (m) of every load frame L, from its first grasp."""
        return [(r, p) for r, p, _ in self._load_poses(self.tree.tip_poses(q))]

    def load_velocities(self, q: object, qd: object) -> np.ndarray:
        """``V_c`` per load ``(n_loads, 6)``: ``[omega; v_com]`` (rad/s, m/s), world axes.

        Taken from each load's first grasp (the tip twist transported to the COM).
        """
        return self._load_twists(self.tree.tip_poses(q), self.tree.tip_velocities(q, qd))

    def load_mass_matrix(self, q: object) -> np.ndarray:
        """``M_c`` (6 n_loads square): per load ``diag(I_W, m 1)`` (kg m^2, kg)."""
        m_c = np.zeros((self.n_load_coords, self.n_load_coords))
        for k, (load, (r_wl, _, _)) in enumerate(
            zip(self.loads, self._load_poses(self.tree.tip_poses(q)), strict=True)
        ):
            m_c[6 * k : 6 * k + 3, 6 * k : 6 * k + 3] = r_wl @ load.inertia @ r_wl.T
            m_c[6 * k + 3 : 6 * k + 6, 6 * k + 3 : 6 * k + 6] = load.mass * np.eye(3)
        return m_c

    def load_bias_forces(self, q: object, qd: object) -> np.ndarray:
        """``b_c`` (6 n_loads): per load ``[omega x I_W omega; -m g]`` (N m, N), world, COM."""
        m_c = self.load_mass_matrix(q)
        v_c = self.load_velocities(q, qd)
        b_c = np.zeros(self.n_load_coords)
        for k, load in enumerate(self.loads):
            omega = v_c[k, :3]
            b_c[6 * k : 6 * k + 3] = np.cross(
                omega, m_c[6 * k : 6 * k + 3, 6 * k : 6 * k + 3] @ omega
            )
            b_c[6 * k + 3 : 6 * k + 6] = -load.mass * self.tree.gravity
        return b_c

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
            g[rows, cols] = -p @ _transport(tips[grasp.arm][1] - loads[grasp.load][2])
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
        return _svd_rank(g, self.rcond)[3] if g.size else 0

    def self_stresses(self, q: object) -> np.ndarray:
        """Orthonormal basis (6 n_grasps x (n_constraints - rank)) of the self-stresses.

        Each column is a set of 6-vector grasp wrenches ``S^T u``, ``u`` in ``null(G^T)``,
        that loads neither the joints nor the loads (an internal squeeze of a redundant
        closure), transmissible by every grasp's type; empty when ``G`` has full row rank.
        """
        g = self.constraint_jacobian(q)
        if not g.size:
            return np.zeros((0, 0))
        u, _, _, rank = _svd_rank(g, self.rcond)
        return self.constraint_selection(q).T @ u[:, rank:]

    def acceleration_residual(
        self, q: object, qd: object, qdd: object, load_accelerations: object
    ) -> np.ndarray:
        """``G [qdd; a_c] + gamma`` (n_constraints; rad/s^2, m/s^2): zero on the dynamics."""
        a = np.concatenate(
            [self._split(qdd, "qdd"), np.asarray(load_accelerations, dtype=float).reshape(-1)]
        )
        return self.constraint_jacobian(q) @ a + self.constraint_bias(q, qd)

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
        x_inv = [_transport(-r) for r in lever]  # X_i^-1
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
            x_i = _transport(lever[i])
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
                net = net - _transport(lever[i]).T @ wrenches[i]
            wrenches[load.grasps[0]] = x_inv[load.grasps[0]].T @ net
        return qdd, alpha.reshape(-1, 6), self._on_load_forces_moved(q_, qd_, tau, wrenches)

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
                    d_res[ang] = _right_jacobian_inverse(phi) @ r_des.T @ (j_1[:3] - j_i[:3])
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
                x = _transport(tips[grasp.arm][1] - tips[first.arm][1])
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
        u, s, vt, rank = _svd_rank(a, self.rcond)
        return vt[:rank].T @ ((u[:, :rank].T) / s[:rank, None])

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
