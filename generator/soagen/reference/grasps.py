"""The closed-chain reference's loads and grasps, and the loads' kinematics and inertia.

Job: evaluate a :class:`~soagen.model.topology.Topology`'s loads and grasps to floats on top
of the tree reference (:class:`~soagen.reference.numeric.NumericModel`, ``self.tree``),
number the grasps' constraint rows, and give each load's pose, twist ``V_c``, mass matrix
``M_c`` and bias force ``b_c`` from its first grasp's tip. The layers above
(:mod:`.closure_kinematics`, :mod:`.numeric_closure`) add the constraints, the assembly and
the KKT dynamics.

Units SI (m, kg, kg m^2, rad/s, m/s, N, N m). Frames: a load's frame L and COM are given in
the topology; ``R_WL = R_WT1 R_LT1^T``, ``p_WL = p_T1 - R_WL p_LT1`` from the tip frame T1
of its first grasp; twists ``[omega; v_com]`` and wrenches ``[torque; force]`` in world
axes, at the load's COM. The model: :mod:`soagen.reference.numeric_closure`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from soagen.model.expressions import Scalar, evaluate_float
from soagen.model.topology import Topology
from soagen.reference.numeric import NumericModel
from soagen.reference.spatial_np import rpy_matrix

__all__ = ["DEFAULT_RCOND", "GRASP_ROWS", "ClosureLoads"]

DEFAULT_RCOND = 1e-10
"""Relative singular-value cut-off of the constraint Jacobians.

See :mod:`soagen.reference.numeric_closure`, "Solution method".
"""

GRASP_ROWS: dict[str, int] = {"rigid": 6, "ball": 3, "revolute": 5}
"""Constraint rows (velocity and closure) of a grasp of each type."""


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


class ClosureLoads:
    """The tree, the evaluated loads and grasps, and the loads' kinematics and inertia.

    The base of :class:`~soagen.reference.numeric_closure.ClosedChainNumeric` (see there
    for the arguments, coordinates and the grasp and closure row numbering).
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
        for i, evaluated in enumerate(self.grasps):
            rows.append(slice(row, row + evaluated.n_rows))
            row += evaluated.n_rows
            n = 0 if i in first else evaluated.n_rows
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
