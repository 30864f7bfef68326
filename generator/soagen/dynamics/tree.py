"""Stage 3: the recursions of tree dynamics over the operators of :mod:`soagen.dynamics.kinematics`.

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
from soagen.dynamics.joint_forces import terrain_lifts
from soagen.dynamics.kinematics import LinkOperators, TreeOperators
from soagen.dynamics.spatial import (
    cross,
    dot,
    phi,
    phi_T_P_phi,
    phi_T_times,
    phi_times,
    symmetric_difference,
)
from soagen.model.topology import (
    Topology,
)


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
        G_k = arts[i].G
        if G_k is not None:  # a link with a joint (D, G exist together)
            qdd_k = nu[i] - G_k.T @ alpha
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
    """Gravity -sum m g . p_com plus joint springs sum k (q - rest)^2 / 2 (J).

    A slip law's horizontal tire springs are left out: their work is the tire law's
    deflection power (:mod:`soagen.dynamics.tire_law`).
    """
    g = column(alg, topology.gravity, env)
    total = alg.constant(0.0)
    for arm in tree.arms:
        for op in arm.links:
            total = total - op.m * dot(g, op.p + op.c)
    for load in tree.loads:
        total = total - load.m * dot(g, load.c)
    lifts = terrain_lifts(alg, tree, env)
    k = 0
    replaced = topology.slip_springs  # a slip law's springs store no potential of their own
    for joint in topology.joints:
        h = lifts[joint.name][0] if joint.name in lifts else 0
        for i in range(joint.nv):
            if joint.name in replaced:
                k += 1
                continue
            dq = q[k] - h - scalar(alg, joint.rest[i], env)
            if joint.unilateral:  # stores energy only while compressed
                dq = alg.if_positive(-dq, dq, alg.constant(0.0))
            total = total + scalar(alg, joint.stiffness[i], env) * dq * dq / 2
            k += 1
    return total
