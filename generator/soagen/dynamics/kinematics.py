"""The tree's operators at symbolic coordinates: each link's pose, phi, H, velocity and bias terms.

World axes throughout (README Notation): O_k the origin of link k (m), l_{k-1,k} the
vector between origins, H_k the joint-axis map, V_k = [omega_k; v_k] and the bias
acceleration a_k of the paper's recursion (1); loads carried by their grasps' tips.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from soagen.dynamics.algebra import Algebra, Mat, Sym, column, scalar
from soagen.dynamics.joints import joint_kind
from soagen.dynamics.spatial import (
    bias_force,
    cross,
    phi_times,
    rpy,
    spatial_inertia,
)
from soagen.model.topology import (
    Arm,
    Grasp,
    Inertia,
    Link,
    Load,
    Placement,
    Topology,
)


@dataclass
class LinkOperators:
    """One link's operators at the symbolic state (the "Data" of one build).

    Frames: R (link axes -> world), p (O_k in world), l = l_{k-1,k} (world),
    H (6 x nv_k), M (6x6 about O_k), c = l_{k,c}, V, a, b: all in world axes.
    """

    link: Link
    dofs: slice
    R: Mat
    p: Mat
    l: Mat
    H: Mat
    m: Sym
    c: Mat
    M: Mat
    V: Mat
    a: Mat
    b: Mat
    parent: int = -1
    """Index in ``TreeOperators.links`` of the parent link; -1 for a fixed base."""
    P_dot: Mat | None = None
    """A rolling wheel's contact-point velocity on the ground (world, m/s); else None."""


@dataclass
class ArmOperators:
    """An arm's operators: its links base to tip and its tip frame."""

    arm: Arm
    links: list[LinkOperators]
    R_tip: Mat
    p_tip: Mat
    l_tip: Mat
    V_tip: Mat
    contact: Mat | None = None
    """A rolling base's contact point (x, y) on the ground (m, world); else None."""


@dataclass
class LoadOperators:
    """A common load carried by the tip of its first grasp's arm (world axes).

    R, p: load frame L (placed by ``carrier``, the first grasp's arm); c: its centre of
    mass (world position); m its mass; I_c its inertia about c in world axes. Its inertia
    is added to the last links of the arms whose grasps share it (all on ``carrier`` by
    default), so every tree algorithm sees it.
    """

    load: Load
    carrier: int
    R: Mat
    p: Mat
    c: Mat
    m: Sym
    I_c: Mat


@dataclass
class TreeOperators:
    """All arms' operators at the symbolic state (q, qd) and parameters ``env``."""

    arms: list[ArmOperators]
    nv: int
    alpha_0: Mat
    loads: list[LoadOperators]
    links: list[LinkOperators]
    """Every link, parents before children; ``arms[a].links`` are views of these."""

    def __post_init__(self) -> None:
        self._positions = {id(x): i for i, x in enumerate(self.links)}

    def index(self, op: LinkOperators) -> int:
        """Position of ``op`` in :attr:`links`."""
        return self._positions[id(op)]

    def chain(self, op: LinkOperators) -> list[LinkOperators]:
        """The links from the root of ``op``'s branch down to ``op`` itself."""
        out, i = [], self.index(op)
        while i >= 0:
            out.append(self.links[i])
            i = self.links[i].parent
        return out[::-1]


def placement(alg: Algebra, place: Placement, env: Mapping[str, Sym]) -> tuple[Mat, Mat]:
    """(R, p) of a fixed frame in its parent frame."""
    r, pitch, yaw = (scalar(alg, v, env) for v in place.rpy)
    return rpy(alg, r, pitch, yaw), column(alg, place.position, env)


def inertia_matrix(alg: Algebra, inertia: Inertia, env: Mapping[str, Sym]) -> Mat:
    """The 3x3 inertia about the centre of mass, in the body's axes (kg m^2)."""
    return alg.matrix([[scalar(alg, v, env) for v in row] for row in inertia.rows()])


def bias_acceleration(alg: Algebra, w_prev: Mat, l: Mat, H: Mat, qd: Mat, own: Mat) -> Mat:
    """a_k = alpha_k - phi_{k,k-1} alpha_{k-1} - H_k qdd_k, the velocity-product term of (2).

    angular: w_{k-1} x w_rel + own_w
    linear:  w_{k-1} x (w_{k-1} x l_{k-1,k}) + 2 w_{k-1} x v_rel + own_v
    with w_rel, v_rel = H_k qd_k and ``own`` = H_dot_k qd_k, the joint's own term (world
    axes; JointKind.bias). For one-DOF joints this is paper 000's
    a_k = [w^_{k-1} w_k; w^_{k-1} w^_{k-1} l_{k-1,k}] (plus the Coriolis term of a slider).
    """
    rel = H @ qd
    w_rel, v_rel = rel[0:3, :], rel[3:6, :]
    ang = cross(alg, w_prev, w_rel)
    lin = cross(alg, w_prev, cross(alg, w_prev, l)) + 2 * cross(alg, w_prev, v_rel)
    return alg.vertcat([ang, lin]) + own


def arm_operators(
    alg: Algebra,
    arm: Arm,
    first_dof: int,
    q: Mat,
    qd: Mat,
    env: Mapping[str, Sym],
    support: tuple[int, LinkOperators] | None = None,
    first_index: int = 0,
    contact: Mat | None = None,
) -> ArmOperators:
    """Forward kinematics and the per-link operators of one arm, base to tip, (1)-(3).

    ``support`` = (index, link) when the arm's base frame is fixed in that link;
    ``first_index`` is the position of the arm's first link in the global link list;
    ``contact`` the ground (x, y) of a rolling base's contact point (m, world).
    """
    R_P, p_P = placement(alg, arm.base, env)
    if arm.rolling is not None:  # the contact point P on the ground; V_b- = 0 there
        assert contact is not None, "a rolling arm needs its contact coordinates"
        p_P = alg.vertcat([contact, alg.matrix([[scalar(alg, arm.rolling.ground, env)]])])
    V_P, origin, parent = alg.zeros(6, 1), p_P, -1
    if support is not None:
        parent, body = support
        R_P, p_P = body.R @ R_P, body.p + body.R @ p_P
        V_P, origin = body.V, body.p  # propagate from the supporting link's origin
    links: list[LinkOperators] = []
    k = first_dof
    for link in arm.links:
        kind = joint_kind(link.joint, scalar(alg, link.joint.radius, env))
        dofs = slice(k, k + kind.nv)
        q_k, qd_k = q[dofs, :], qd[dofs, :]
        R_fix, offset = placement(alg, Placement(link.offset, link.rpy), env)
        R_J = R_P @ R_fix
        R = R_J @ kind.rotation(alg, q_k)
        p = p_P + R_P @ offset + R_J @ kind.translation(alg, q_k)
        w_axes, v_axes = kind.axes(alg, q_k)
        H = alg.vertcat([R_J @ w_axes, R_J @ v_axes])
        l = p - origin
        m = scalar(alg, link.mass, env)
        c = R @ column(alg, link.com, env)
        M = spatial_inertia(alg, m, c, R @ inertia_matrix(alg, link.inertia, env) @ R.T)
        V = phi_times(alg, l, V_P) + H @ qd_k  # (1)
        own = kind.bias(alg, q_k, qd_k)
        own = alg.vertcat([R_J @ own[0:3, :], R_J @ own[3:6, :]])
        a = bias_acceleration(alg, V_P[0:3, :], l, H, qd_k, own)
        b = bias_force(alg, M, m, c, V[0:3, :])
        rate = kind.contact_rate(alg, q_k, qd_k)
        P_dot = None if rate is None else R_J @ rate
        links.append(LinkOperators(link, dofs, R, p, l, H, m, c, M, V, a, b, parent, P_dot))
        R_P, p_P, V_P, origin = R, p, V, p
        parent = first_index + len(links) - 1
        k += kind.nv
    R_t, p_t = placement(alg, arm.tip, env)
    l_tip = R_P @ p_t
    V_tip = phi_times(alg, l_tip, V_P)
    return ArmOperators(arm, links, R_P @ R_t, p_P + l_tip, l_tip, V_tip, contact)


def tree_operators(
    alg: Algebra,
    topology: Topology,
    q: Mat,
    qd: Mat,
    env: Mapping[str, Sym],
    contacts: Mat | None = None,
) -> TreeOperators:
    """Operators of every arm at state (q, qd); env maps parameter names to scalars.

    ``contacts`` holds the rolling bases' contact points (x, y) on the ground, arm by arm
    (``topology.contact_names``); q, qd are the tree coordinates.
    """
    arms: list[ArmOperators] = []
    nodes: list[LinkOperators] = []
    by_name: dict[str, int] = {}
    k, c = 0, 0
    for arm in topology.arms:
        support, contact = None, None
        if arm.base_body:
            i = by_name[arm.base_body]
            support = (i, nodes[i])
        if arm.rolling is not None:
            assert contacts is not None, "rolling bases need their contact coordinates"
            contact, c = contacts[c : c + 2, :], c + 2
        ops = arm_operators(alg, arm, k, q, qd, env, support, len(nodes), contact)
        for op in ops.links:
            by_name[op.link.name] = len(nodes)
            nodes.append(op)
        arms.append(ops)
        k += arm.nv
    g = column(alg, topology.gravity, env)
    alpha_0 = alg.vertcat([alg.zeros(3, 1), -g])  # (22) base accelerates at -g
    index = {arm.name: i for i, arm in enumerate(topology.arms)}
    loads = [carry_load(alg, arms, index[load.grasps[0].arm], load, env) for load in topology.loads]
    return TreeOperators(arms, topology.nv, alpha_0, loads, nodes)


def grasp_frame(alg: Algebra, grasp: Grasp, env: Mapping[str, Sym]) -> tuple[Mat, Mat]:
    """(R_LT, p_LT): the holding tip frame T in the load frame L."""
    return placement(alg, Placement(grasp.position, grasp.rpy), env)


def carry_load(
    alg: Algebra, arms: list[ArmOperators], carrier: int, load: Load, env: Mapping[str, Sym]
) -> LoadOperators:
    """Weld ``load`` to the tips that share it: add their parts of its M and b (3).

    L from the first grasp: R_WL = R_WT R_LT^T, p_WL = p_T - R_WL p_LT. Each rigid grasp
    with a share s carries s M_L on its arm's last link, placed by that arm's own tip (on
    the closure all tips agree), so that no tip-side joint moves nothing.
    """
    index = {arm.arm.name: i for i, arm in enumerate(arms)}
    m = scalar(alg, load.mass, env)
    pose = None
    for grasp in load.grasps:
        R, p, c, I_c = load_pose(alg, arms[index[grasp.arm]], grasp, load, env)
        if pose is None:
            pose = (R, p, c, I_c)
        if grasp.share == 0:
            continue
        last = arms[index[grasp.arm]].links[-1]
        M_L = spatial_inertia(alg, grasp.share * m, c - last.p, grasp.share * I_c)
        last.M = last.M + M_L
        last.b = last.b + bias_force(alg, M_L, grasp.share * m, c - last.p, last.V[0:3, :])
    assert pose is not None
    R, p, c, I_c = pose
    return LoadOperators(load, carrier, R, p, c, m, I_c)


def load_pose(
    alg: Algebra, arm: ArmOperators, grasp: Grasp, load: Load, env: Mapping[str, Sym]
) -> tuple[Mat, Mat, Mat, Mat]:
    """(R_WL, p_WL, centre of mass, I_c in world axes) of a load as ``arm``'s tip holds it."""
    R_LT, p_LT = grasp_frame(alg, grasp, env)
    R = arm.R_tip @ R_LT.T
    p = arm.p_tip - R @ p_LT
    c = p + R @ column(alg, load.com, env)
    return R, p, c, R @ inertia_matrix(alg, load.inertia, env) @ R.T
