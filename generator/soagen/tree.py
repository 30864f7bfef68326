"""Stage 2-3: spatial operators and tree dynamics of independent serial arms.

Paper 000 §II-B, in world axes. For link k of an arm (k = 1..n, base k = 0):

(1)  V_k = phi_{k,k-1} V_{k-1} + H_k qd_k                  V = phi H qd
(2)  alpha_k = phi_{k,k-1} alpha_{k-1} + H_k qdd_k + a_k     alpha = phi (H qdd + a)
(3)  F_k = phi_{k+1,k}^T F_{k+1} + M_k alpha_k + b_k         f = phi^T (M alpha + b + sigma_t^T F_t)
(4)  T_k = H_k^T F_k                                         T = H^T f
(5)  T = M qdd + C + J^T F_t,   M = H^T phi^T M phi H,   C = H^T phi^T (M phi a + b)
(6)  qdd = M^-1 (T - C - J^T F_t)
(22) gravity enters as the base acceleration: alpha_0 = -g (a <- a + sigma_b g)

The arms are independent trees: every operator here is block diagonal over arms, and the
recursions run arm by arm. Nothing here forms a 6n x 6n operator; the recursions are the
operators' O(N) factorised forms (Rodriguez-Jain-Kreutz).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from soagen.algebra import Algebra, Mat, Sym, column, scalar
from soagen.joints import joint_kind
from soagen.spatial import bias_force, cross, dot, phi, phi_T_times, phi_times, rpy, spatial_inertia
from soagen.topology import Arm, Link, Placement, Topology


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


@dataclass
class ArmOperators:
    """An arm's operators: its links base to tip and its tip frame."""

    arm: Arm
    links: list[LinkOperators]
    R_tip: Mat
    p_tip: Mat
    l_tip: Mat
    V_tip: Mat


@dataclass
class TreeOperators:
    """All arms' operators at the symbolic state (q, qd) and parameters ``env``."""

    arms: list[ArmOperators]
    nv: int
    alpha_0: Mat


def placement(alg: Algebra, place: Placement, env: Mapping[str, Sym]) -> tuple[Mat, Mat]:
    """(R, p) of a fixed frame in its parent frame."""
    r, pitch, yaw = (scalar(alg, v, env) for v in place.rpy)
    return rpy(alg, r, pitch, yaw), column(alg, place.position, env)


def inertia_matrix(alg: Algebra, link: Link, env: Mapping[str, Sym]) -> Mat:
    """The 3x3 inertia about the centre of mass, in link axes."""
    return alg.matrix([[scalar(alg, v, env) for v in row] for row in link.inertia.rows()])


def bias_acceleration(alg: Algebra, w_prev: Mat, l: Mat, H: Mat, qd: Mat) -> Mat:
    """a_k = alpha_k - phi_{k,k-1} alpha_{k-1} - H_k qdd_k, the velocity-product term of (2).

    angular: w_{k-1} x w_rel + sum_{j<i} (h_j qd_j) x (h_i qd_i)
    linear:  w_{k-1} x (w_{k-1} x l_{k-1,k}) + 2 w_{k-1} x v_rel
    with w_rel, v_rel = H_k qd_k. For one-DOF joints this is paper 000's
    a_k = [w^_{k-1} w_k; w^_{k-1} w^_{k-1} l_{k-1,k}] (plus the Coriolis term of a slider).
    """
    rel = H @ qd
    w_rel, v_rel = rel[0:3, :], rel[3:6, :]
    ang = cross(alg, w_prev, w_rel)
    for i in range(H.shape[1]):
        for j in range(i):
            ang = ang + cross(alg, H[0:3, j] * qd[j], H[0:3, i] * qd[i])
    lin = cross(alg, w_prev, cross(alg, w_prev, l)) + 2 * cross(alg, w_prev, v_rel)
    return alg.vertcat([ang, lin])


def arm_operators(
    alg: Algebra, arm: Arm, first_dof: int, q: Mat, qd: Mat, env: Mapping[str, Sym]
) -> ArmOperators:
    """Forward kinematics and the per-link operators of one arm, base to tip, (1)-(3)."""
    R_P, p_P = placement(alg, arm.base, env)
    V_P = alg.zeros(6, 1)
    links: list[LinkOperators] = []
    k = first_dof
    for link in arm.links:
        kind = joint_kind(link.joint)
        dofs = slice(k, k + kind.nv)
        q_k, qd_k = q[dofs, :], qd[dofs, :]
        R_fix, offset = placement(alg, Placement(link.offset, link.rpy), env)
        R_J = R_P @ R_fix
        R = R_J @ kind.rotation(alg, q_k)
        p = p_P + R_P @ offset + R_J @ kind.translation(alg, q_k)
        w_axes, v_axes = kind.axes(alg, q_k)
        H = alg.vertcat([R_J @ w_axes, R_J @ v_axes])
        l = p - p_P
        m = scalar(alg, link.mass, env)
        c = R @ column(alg, link.com, env)
        M = spatial_inertia(alg, m, c, R @ inertia_matrix(alg, link, env) @ R.T)
        V = phi_times(alg, l, V_P) + H @ qd_k  # (1)
        a = bias_acceleration(alg, V_P[0:3, :], l, H, qd_k)
        b = bias_force(alg, M, m, c, V[0:3, :])
        links.append(LinkOperators(link, dofs, R, p, l, H, m, c, M, V, a, b))
        R_P, p_P, V_P = R, p, V
        k += kind.nv
    R_t, p_t = placement(alg, arm.tip, env)
    l_tip = R_P @ p_t
    return ArmOperators(arm, links, R_P @ R_t, p_P + l_tip, l_tip, phi_times(alg, l_tip, V_P))


def tree_operators(
    alg: Algebra, topology: Topology, q: Mat, qd: Mat, env: Mapping[str, Sym]
) -> TreeOperators:
    """Operators of every arm at state (q, qd); env maps parameter names to scalars."""
    arms, k = [], 0
    for arm in topology.arms:
        arms.append(arm_operators(alg, arm, k, q, qd, env))
        k += arm.nv
    g = column(alg, topology.gravity, env)
    alpha_0 = alg.vertcat([alg.zeros(3, 1), -g])  # (22) base accelerates at -g
    return TreeOperators(arms, topology.nv, alpha_0)


def joint_forces(
    alg: Algebra, topology: Topology, q: Mat, qd: Mat, tau: Mat, env: Mapping[str, Sym]
) -> Mat:
    """T: actuator inputs tau on the actuated DOF, minus joint springs and dampers (N m, N)."""
    T = [alg.constant(0.0) for _ in range(topology.nv)]
    for i, dof in enumerate(topology.actuated_dofs):
        T[dof] = T[dof] + tau[i]
    k = 0
    for joint in topology.joints:
        for i in range(joint.nv):
            kk, q0 = scalar(alg, joint.stiffness[i], env), scalar(alg, joint.rest[i], env)
            d = scalar(alg, joint.damping[i], env)
            T[k] = T[k] - kk * (q[k] - q0) - d * qd[k]
            k += 1
    return alg.matrix([[t] for t in T])


def _stack(alg: Algebra, parts: Sequence[Mat], nv: int) -> Mat:
    return alg.vertcat(list(parts)) if parts else alg.zeros(nv, 1)


def inverse_dynamics(
    alg: Algebra, tree: TreeOperators, qdd: Mat | None, F_t: Sequence[Mat] | None = None
) -> Mat:
    """T = M qdd + C + J^T F_t by the recursions (2)-(4); qdd=None means zero (gives C).

    F_t[i] is the wrench [tau; f] that arm i's tip applies to its environment, at the tip
    point, world axes.
    """
    T: list[Mat] = []
    for i, arm in enumerate(tree.arms):
        alphas, alpha = [], tree.alpha_0
        for op in arm.links:
            alpha = phi_times(alg, op.l, alpha) + op.a  # (2)
            if op.H.shape[1] and qdd is not None:
                alpha = alpha + op.H @ qdd[op.dofs, :]
            alphas.append(alpha)
        F = phi_T_times(alg, arm.l_tip, F_t[i]) if F_t is not None else alg.zeros(6, 1)
        torques: list[Mat] = []
        for j in reversed(range(len(arm.links))):
            op = arm.links[j]
            F = F + op.M @ alphas[j] + op.b  # (3)
            if op.H.shape[1]:
                torques.append(op.H.T @ F)  # (4)
            F = phi_T_times(alg, op.l, F)
        T.extend(reversed(torques))
    return _stack(alg, T, tree.nv)


def bias_forces(alg: Algebra, tree: TreeOperators) -> Mat:
    """C = H^T phi^T (M phi a + b) with gravity in a (5): Coriolis, centrifugal, gravity."""
    return inverse_dynamics(alg, tree, None)


def mass_matrix(alg: Algebra, tree: TreeOperators) -> Mat:
    """M = H^T phi^T M phi H (4), by composite bodies R_k = M_k + phi^T R_{k+1} phi.

    Block diagonal over arms; within an arm, column block j is H_i^T phi(j,i)^T R_j H_j.
    """
    Mm = alg.zeros(tree.nv, tree.nv)
    for arm in tree.arms:
        R = [op.M for op in arm.links]
        for j in reversed(range(1, len(arm.links))):
            P = phi(alg, arm.links[j].l)
            R[j - 1] = R[j - 1] + P.T @ R[j] @ P
        for j, op_j in enumerate(arm.links):
            if not op_j.H.shape[1]:
                continue
            X = R[j] @ op_j.H
            for i in reversed(range(j + 1)):
                op_i = arm.links[i]
                if op_i.H.shape[1]:
                    block = op_i.H.T @ X
                    Mm[op_i.dofs, op_j.dofs] = block
                    Mm[op_j.dofs, op_i.dofs] = block.T
                X = phi_T_times(alg, op_i.l, X)
    return Mm


def forward_dynamics_composite(alg: Algebra, tree: TreeOperators, T: Mat) -> Mat:
    """Qdd = M^-1 (T - C) (6), solving each arm's diagonal block of M on its own."""
    Mm, C = mass_matrix(alg, tree), bias_forces(alg, tree)
    rhs = T - C
    out = []
    for arm in tree.arms:
        dofs = [d for op in arm.links for d in range(op.dofs.start, op.dofs.stop)]
        if dofs:
            s = slice(dofs[0], dofs[-1] + 1)
            out.append(alg.solve(Mm[s, s], rhs[s, :]))
    return _stack(alg, out, tree.nv)


def forward_dynamics_aba(alg: Algebra, tree: TreeOperators, T: Mat) -> Mat:
    """Qdd by the articulated-body (innovations) recursion, O(N) per arm.

    Tip to base, with P^+_{n+1} = 0, z^+_{n+1} = 0:
      P_k = M_k + phi^T P^+_{k+1} phi,  z_k = phi^T z^+_{k+1} + b_k
      D_k = H_k^T P_k H_k,  G_k = P_k H_k D_k^-1,  eps_k = T_k - H_k^T (z_k + P_k a_k)
      P^+_k = P_k - G_k H_k^T P_k,  z^+_k = z_k + P_k a_k + G_k eps_k
    Base to tip, alpha^+_1 = phi_{1,0} alpha_0:
      qdd_k = D_k^-1 eps_k - G_k^T alpha^+_k,  alpha_k = alpha^+_k + H_k qdd_k + a_k
    Derived from (2)-(4) with F_k = P^+_k alpha^+_k + z^+_k (README §Derivations).
    """
    out: list[Mat] = []
    for arm in tree.arms:
        n = len(arm.links)
        nu: list[Mat | None] = [None] * n
        G: list[Mat | None] = [None] * n
        Pp, zp = alg.zeros(6, 6), alg.zeros(6, 1)
        for k in reversed(range(n)):
            op = arm.links[k]
            if k < n - 1:
                P_next = phi(alg, arm.links[k + 1].l)
                P = op.M + P_next.T @ Pp @ P_next
                z = phi_T_times(alg, arm.links[k + 1].l, zp) + op.b
            else:
                P, z = op.M, op.b
            za = z + P @ op.a
            if op.H.shape[1]:
                PH = P @ op.H
                D = op.H.T @ PH
                eps = T[op.dofs, :] - op.H.T @ za
                Gk = alg.solve(D, PH.T).T  # P H D^-1 (D symmetric)
                nu[k], G[k] = alg.solve(D, eps), Gk
                Pp, zp = P - Gk @ PH.T, za + Gk @ eps
            else:
                Pp, zp = P, za
        alpha = tree.alpha_0
        for k, op in enumerate(arm.links):
            alpha = phi_times(alg, op.l, alpha)  # alpha^+_k
            if op.H.shape[1]:
                qdd_k = nu[k] - G[k].T @ alpha
                out.append(qdd_k)
                alpha = alpha + op.H @ qdd_k
            alpha = alpha + op.a
    return _stack(alg, out, tree.nv)


def tip_jacobian(alg: Algebra, tree: TreeOperators) -> Mat:
    """J = sigma_t phi H (paper 000 (2)): V_t = J qd, rows 6 per arm, [omega; v_tip] world.

    Column block of joint j is phi(p_tip - p_j) H_j: rigid transport of its axis to the tip.
    """
    rows = []
    for arm in tree.arms:
        J = alg.zeros(6, tree.nv)
        for op in arm.links:
            if op.H.shape[1]:
                J[:, op.dofs] = phi(alg, arm.p_tip - op.p) @ op.H
        rows.append(J)
    return alg.vertcat(rows)


def kinetic_energy(alg: Algebra, tree: TreeOperators) -> Sym:
    """Sum of V_k^T M_k V_k / 2 over all links (J)."""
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
    k = 0
    for joint in topology.joints:
        for i in range(joint.nv):
            dq = q[k] - scalar(alg, joint.rest[i], env)
            total = total + scalar(alg, joint.stiffness[i], env) * dq * dq / 2
            k += 1
    return total
