"""Stage 2-3: spatial operators and tree dynamics of independent serial arms.

Paper 000 §II-B, in world axes. For link k of an arm (k = 1..n, base k = 0):

(1)  V_k = phi_{k,k-1} V_{k-1} + H_k qd_k                  V = phi H qd
(2)  alpha_k = phi_{k,k-1} alpha_{k-1} + H_k qdd_k + a_k     alpha = phi (H qdd + a)
(3)  F_k = phi_{k+1,k}^T F_{k+1} + M_k alpha_k + b_k         f = phi^T (M alpha + b + sigma_t^T F_t)
(4)  T_k = H_k^T F_k                                         T = H^T f
(5)  T = M qdd + C + J^T F_t,   M = H^T phi^T M phi H,   C = H^T phi^T (M phi a + b)
(6)  qdd = M^-1 (T - C - J^T F_t)
(22) gravity enters as the base acceleration: alpha_0 = -g (a <- a + sigma_b g)

A rolling base (a wheel on the ground) has V_b- = 0 at the wheel's material contact
point; its non-zero acceleration there enters through the rolling joint's own bias term
(joints.RollingContact), and its contact point's ground position is an input of the tree.

The links of all arms form one tree: ``TreeOperators.links`` in topological order, each
with the index of its parent link (-1: a fixed base in the world; an arm whose base sits
on a link of an earlier arm continues that link's branch). An arm's first l is measured
from its parent's origin. The recursions run over that tree; arms on fixed bases stay
independent blocks. Nothing here forms a 6n x 6n operator: the recursions are the
operators' O(N) factorised forms (Rodriguez-Jain-Kreutz).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from soagen.dynamics.algebra import Algebra, Mat, Sym, column, scalar
from soagen.dynamics.joints import joint_kind
from soagen.dynamics.spatial import (
    bias_force,
    cross,
    dot,
    phi,
    phi_T_P_phi,
    phi_T_times,
    phi_times,
    rpy,
    spatial_inertia,
    symmetric_difference,
)
from soagen.model.expressions import value_and_gradient
from soagen.model.topology import (
    Arm,
    Grasp,
    Inertia,
    Joint,
    Link,
    Load,
    Placement,
    Rolling,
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


def terrain_lifts(
    alg: Algebra, tree: TreeOperators, env: Mapping[str, Sym]
) -> dict[str, tuple[Sym, Sym]]:
    """Tire joint name -> (h, h_dot): the terrain platform under each rolling contact.

    h = h(x, y) at the contact point (m) and h_dot = grad h . P_dot (m/s), the platform's
    vertical velocity V_s as the contact moves over the terrain (paper 001, V_s).
    """
    lifts: dict[str, tuple[Sym, Sym]] = {}
    for arm in tree.arms:
        rolling = arm.arm.rolling
        if rolling is None or not rolling.tire:
            continue
        assert arm.contact is not None
        P_dot = arm.links[rolling.wheel].P_dot
        assert P_dot is not None
        if rolling.terrain is None:
            lifts[rolling.tire] = (alg.constant(0.0), alg.constant(0.0))
            continue
        xy = {"x": arm.contact[0], "y": arm.contact[1]}
        h, grad = value_and_gradient(rolling.terrain, env, xy, alg.functions(), alg.constant)
        lifts[rolling.tire] = (h, grad[0] * P_dot[0] + grad[1] * P_dot[1])
    return lifts


def spring_damper(
    alg: Algebra, joint: Joint, i: int, q: Sym, qd: Sym, env: Mapping[str, Sym]
) -> Sym:
    """The joint's spring and damper force on DOF i at (q, qd) (N m, N).

    -k (q - rest) - c qd; a unilateral joint pushes only, only while q < rest:
    max(0, -k (q - rest) - c qd) there, 0 elsewhere.
    """
    kk, q0 = scalar(alg, joint.stiffness[i], env), scalar(alg, joint.rest[i], env)
    spring = -kk * (q - q0) - scalar(alg, joint.damping[i], env) * qd
    if not joint.unilateral:
        return spring
    push = alg.if_positive(spring, spring, alg.constant(0.0))
    return alg.if_positive(q0 - q, push, alg.constant(0.0))


def rolling_resistance(
    alg: Algebra, rolling: Rolling, N: Sym, s: Sym, env: Mapping[str, Sym]
) -> Sym:
    """-f_r N r s / sqrt(s^2 + s_0^2): the torque against a wheel's spin s (N m)."""
    f_r, r = scalar(alg, rolling.resistance, env), scalar(alg, rolling.radius, env)
    s_0 = scalar(alg, rolling.resistance_speed, env)
    return -f_r * N * r * s / alg.functions()["sqrt"](s * s + s_0 * s_0)


def joint_forces(
    alg: Algebra,
    topology: Topology,
    q: Mat,
    qd: Mat,
    tau: Mat,
    env: Mapping[str, Sym],
    lifts: Mapping[str, tuple[Sym, Sym]] | None = None,
) -> Mat:
    """T: inputs tau, constant joint torques, joint springs and dampers (N m, N).

    ``lifts`` (from :func:`terrain_lifts`) moves each tire spring's ground end by the
    terrain: the spring and damper act on (q - h, qd - h_dot). A rolling base with a
    resistance adds its torque on the wheel's spin, from the tire's normal force.
    """
    lifts = lifts or {}
    T = [alg.constant(0.0) for _ in range(topology.nv)]
    for i, dof in enumerate(topology.actuated_dofs):
        T[dof] = T[dof] + tau[i]
    k = 0
    for arm in topology.arms:
        normal = alg.constant(0.0)
        for link in arm.links:
            joint = link.joint
            h, h_dot = lifts.get(joint.name, (0, 0))
            for i in range(joint.nv):
                force = spring_damper(alg, joint, i, q[k] - h, qd[k] - h_dot, env)
                if arm.rolling is not None and joint.name == arm.rolling.tire:
                    normal = force
                T[k] = T[k] + scalar(alg, joint.torque[i], env) + force
                k += 1
            if joint.kind == "rolling" and arm.rolling is not None and arm.rolling.resistance:
                spin = k - 1
                T[spin] = T[spin] + rolling_resistance(alg, arm.rolling, normal, qd[spin], env)
    return alg.matrix([[t] for t in T])


def _parent_value(values: list[Mat], op: LinkOperators, root: Mat) -> Mat:
    """The parent's entry of ``values``, or ``root`` at a fixed base."""
    return root if op.parent < 0 else values[op.parent]


def link_forces(
    alg: Algebra,
    tree: TreeOperators,
    qdd: Mat | None,
    F_t: Sequence[Mat] | None = None,
    external: Sequence[tuple[int, Mat, Mat]] = (),
) -> list[Mat]:
    """F_k, the spatial force (at O_k, world) that joint k passes to link k, by (2)-(3).

    F_k = sum phi^T F_child + M_k alpha_k + b_k - (external wrenches on link k) with
    alpha from (2) at ``qdd`` (None: zero) and gravity as the base acceleration (22).
    F_t[i] is the wrench [tau; f] arm i's tip applies to its environment (at the tip
    point); ``external`` lists (link index, world point, world force) acting on links.
    """
    alphas: list[Mat] = []
    for op in tree.links:
        alpha = phi_times(alg, op.l, _parent_value(alphas, op, tree.alpha_0)) + op.a  # (2)
        if op.H.shape[1] and qdd is not None:
            alpha = alpha + op.H @ qdd[op.dofs, :]
        alphas.append(alpha)
    F = [op.M @ alpha + op.b for op, alpha in zip(tree.links, alphas, strict=True)]  # (3)
    if F_t is not None:
        for i, arm in enumerate(tree.arms):
            last = tree.index(arm.links[-1])
            F[last] = F[last] + phi_T_times(alg, arm.l_tip, F_t[i])
    for k, at, f in external:
        F[k] = F[k] - alg.vertcat([cross(alg, at - tree.links[k].p, f), f])
    for i in reversed(range(len(tree.links))):
        op = tree.links[i]
        if op.parent >= 0:
            F[op.parent] = F[op.parent] + phi_T_times(alg, op.l, F[i])
    return F


def inverse_dynamics(
    alg: Algebra, tree: TreeOperators, qdd: Mat | None, F_t: Sequence[Mat] | None = None
) -> Mat:
    """T = M qdd + C + J^T F_t by the recursions (2)-(4); qdd=None means zero (gives C).

    F_t[i] is the wrench [tau; f] that arm i's tip applies to its environment, at the tip
    point, world axes.
    """
    F = link_forces(alg, tree, qdd, F_t)
    T = alg.zeros(tree.nv, 1)
    for op, F_k in zip(tree.links, F, strict=True):
        if op.H.shape[1]:
            T[op.dofs, :] = op.H.T @ F_k  # (4)
    return T


def bias_forces(alg: Algebra, tree: TreeOperators) -> Mat:
    """C = H^T phi^T (M phi a + b) with gravity in a (5): Coriolis, centrifugal, gravity."""
    return inverse_dynamics(alg, tree, None)


def mass_matrix(alg: Algebra, tree: TreeOperators) -> Mat:
    """M = H^T phi^T M phi H (4), by composite bodies R_k = M_k + sum phi^T R_child phi.

    Column block j is H_i^T phi(j,i)^T R_j H_j for i on the path from j to its root.
    """
    Mm = alg.zeros(tree.nv, tree.nv)
    R = [op.M for op in tree.links]
    for i in reversed(range(len(tree.links))):
        op = tree.links[i]
        if op.parent >= 0:
            R[op.parent] = R[op.parent] + phi_T_P_phi(alg, op.l, R[i])
    for j, op_j in enumerate(tree.links):
        if not op_j.H.shape[1]:
            continue
        X, i = R[j] @ op_j.H, j
        while i >= 0:
            op_i = tree.links[i]
            if op_i.H.shape[1]:
                block = op_i.H.T @ X
                Mm[op_i.dofs, op_j.dofs] = block
                Mm[op_j.dofs, op_i.dofs] = block.T
            X = phi_T_times(alg, op_i.l, X)
            i = op_i.parent
    return Mm


def components(tree: TreeOperators) -> list[list[int]]:
    """DOF indices of each independent subtree (an arm on a fixed base and its riders)."""
    root_of: list[int] = []
    for i, op in enumerate(tree.links):
        root_of.append(i if op.parent < 0 else root_of[op.parent])
    groups: dict[int, list[int]] = {}
    for i, op in enumerate(tree.links):
        groups.setdefault(root_of[i], []).extend(range(op.dofs.start, op.dofs.stop))
    return [dofs for dofs in groups.values() if dofs]


@dataclass
class ArticulatedLink:
    """Articulated-body quantities of one link (independent of velocities and forces)."""

    P: Mat
    PH: Mat | None
    D: Mat | None
    G: Mat | None


def articulated_inertias(alg: Algebra, tree: TreeOperators) -> list[ArticulatedLink]:
    """P_k, D_k = H_k^T P_k H_k, G_k = P_k H_k D_k^-1, tip to base (the ABA's first pass)."""
    P = [op.M for op in tree.links]
    out: list[ArticulatedLink | None] = [None] * len(tree.links)
    for i in reversed(range(len(tree.links))):
        op = tree.links[i]
        Pp = P[i]
        if op.H.shape[1]:
            PH = P[i] @ op.H
            D = op.H.T @ PH
            G = alg.solve(D, PH.T).T  # P H D^-1 (D symmetric)
            out[i] = ArticulatedLink(P[i], PH, D, G)
            Pp = symmetric_difference(alg, P[i], G @ PH.T)  # P - P H D^-1 H^T P
        else:
            out[i] = ArticulatedLink(P[i], None, None, None)
        if op.parent >= 0:
            P[op.parent] = P[op.parent] + phi_T_P_phi(alg, op.l, Pp)
    return [a for a in out if a is not None]


def articulated_solve(
    alg: Algebra, tree: TreeOperators, arts: list[ArticulatedLink], T: Mat, alpha_0: Mat | None
) -> Mat:
    """Qdd of the tree under joint forces T (all tree DOF; one or more columns).

    With ``alpha_0`` the base acceleration (gravity), the velocity terms a_k, b_k are
    included: this is forward dynamics. With ``alpha_0=None`` they are not, and the
    result is M^-1 T.
    """
    n, cols = len(tree.links), T.shape[1]
    z = [alg.zeros(6, cols) for _ in range(n)]
    nu: list[Mat | None] = [None] * n
    for i in reversed(range(n)):
        op, art = tree.links[i], arts[i]
        if alpha_0 is not None:  # forward dynamics: one column
            z[i] = z[i] + op.b + art.P @ op.a
        zp = z[i]
        if art.D is not None:
            eps = T[op.dofs, :] - op.H.T @ z[i]
            nu[i] = alg.solve(art.D, eps)
            zp = z[i] + art.G @ eps
        if op.parent >= 0:
            z[op.parent] = z[op.parent] + phi_T_times(alg, op.l, zp)
    qdd = alg.zeros(tree.nv, cols)
    alphas: list[Mat] = []
    root = alpha_0 if alpha_0 is not None else alg.zeros(6, cols)
    for i, op in enumerate(tree.links):
        alpha = phi_times(alg, op.l, _parent_value(alphas, op, root))  # alpha^+_k
        if arts[i].D is not None:
            qdd_k = nu[i] - arts[i].G.T @ alpha
            qdd[op.dofs, :] = qdd_k
            alpha = alpha + op.H @ qdd_k
        if alpha_0 is not None:
            alpha = alpha + op.a
        alphas.append(alpha)
    return qdd


def forward_dynamics_aba(alg: Algebra, tree: TreeOperators, T: Mat) -> Mat:
    """Qdd by the articulated-body (innovations) recursion, O(N).

    Tip to base, with P^+ = 0, z^+ = 0 beyond the tips, sums over a link's children:
      P_k = M_k + sum phi^T P^+_child phi,  z_k = sum phi^T z^+_child + b_k
      D_k = H_k^T P_k H_k,  G_k = P_k H_k D_k^-1,  eps_k = T_k - H_k^T (z_k + P_k a_k)
      P^+_k = P_k - G_k H_k^T P_k,  z^+_k = z_k + P_k a_k + G_k eps_k
    Base to tip, alpha^+_k = phi_{k,parent} alpha_parent (alpha_0 at a fixed base):
      qdd_k = D_k^-1 eps_k - G_k^T alpha^+_k,  alpha_k = alpha^+_k + H_k qdd_k + a_k
    Derived from (2)-(4) with F_k = P^+_k alpha^+_k + z^+_k (README §Derivations).
    """
    return articulated_solve(alg, tree, articulated_inertias(alg, tree), T, tree.alpha_0)


def inverse_mass_times(alg: Algebra, tree: TreeOperators, X: Mat) -> Mat:
    """M^-1 X by the articulated-body recursion."""
    return articulated_solve(alg, tree, articulated_inertias(alg, tree), X, None)


def tip_jacobian(alg: Algebra, tree: TreeOperators) -> Mat:
    """J = sigma_t phi H (paper 000 (2)): V_t = J qd, rows 6 per arm, [omega; v_tip] world.

    Column block of joint j is phi(p_tip - p_j) H_j: rigid transport of its axis to the tip,
    for the joints on the path from the tip's link to its root.
    """
    rows = []
    for arm in tree.arms:
        J = alg.zeros(6, tree.nv)
        for op in tree.chain(arm.links[-1]):
            if op.H.shape[1]:
                J[:, op.dofs] = phi(alg, arm.p_tip - op.p) @ op.H
        rows.append(J)
    return alg.vertcat(rows)


def kinetic_energy(alg: Algebra, tree: TreeOperators) -> Sym:
    """Sum of V_k^T M_k V_k / 2 over all links, carried loads included (J)."""
    total = alg.constant(0.0)
    for arm in tree.arms:
        for op in arm.links:
            total = total + (op.V.T @ op.M @ op.V)[0, 0] / 2
    return total


def potential_energy(
    alg: Algebra, topology: Topology, tree: TreeOperators, q: Mat, env: Mapping[str, Sym]
) -> Sym:
    """Gravity -sum m g . p_com plus joint springs sum k (q - rest)^2 / 2 (J)."""
    g = column(alg, topology.gravity, env)
    total = alg.constant(0.0)
    for arm in tree.arms:
        for op in arm.links:
            total = total - op.m * dot(g, op.p + op.c)
    for load in tree.loads:
        total = total - load.m * dot(g, load.c)
    lifts = terrain_lifts(alg, tree, env)
    k = 0
    for joint in topology.joints:
        h = lifts[joint.name][0] if joint.name in lifts else 0
        for i in range(joint.nv):
            dq = q[k] - h - scalar(alg, joint.rest[i], env)
            if joint.unilateral:  # stores energy only while compressed
                dq = alg.if_positive(-dq, dq, alg.constant(0.0))
            total = total + scalar(alg, joint.stiffness[i], env) * dq * dq / 2
            k += 1
    return total
