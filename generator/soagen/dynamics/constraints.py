"""Stage 4: closure constraints of common loads and the six-step constrained dynamics.

A load is carried by the tip of its first grasp's arm (tree.carry_load); each further
grasp i welds tip t_i to the load, i.e. to tip t_1 moved rigidly by l = p_ti - p_t1:

(19) V_ti = phi(l) V_t1            =>  G_i qd = 0,  G_i = J_i - phi(l) J_1
     (G_i = A~_i J with the annihilator row A~_i = [-phi(l), I] of A = [I; phi(l)])
     G_i qdd + gamma_i = 0,  gamma_i = a_ti - phi(l) a_t1 - [0; w_t1 x (v_ti - v_t1)]
     (a_t: tip acceleration at qdd = 0 without gravity, i.e. J_dot qd)

The joint equation is M qdd + C + G^T lambda = T, where lambda_i is the wrench that tip
t_i applies to the load (at p_ti, world axes). Paper 000 §II-C, six steps:

1) qdd_f = M^-1 T_bar                 free accelerations (articulated-body recursion)
2) alpha_f = G qdd_f + gamma          constraint violation of the free motion
3) Lambda = G M^-1 G^T                (M^-1 G^T by the same recursion, arm by arm)
4) lambda = Lambda^-1 alpha_f         (the paper's F_c = (A Lambda A^T)^-1 A alpha_f)
5) qdd_e = -M^-1 G^T lambda
6) qdd = qdd_f + qdd_e                (9)-(10)

Redundant rows (e.g. the out-of-plane rows of a planar loop) make Lambda singular; the
analysis stage picks independent rows, and only those enter steps 2-5.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from soagen.dynamics.algebra import Algebra, Mat, Sym, pick
from soagen.dynamics.forces import Point
from soagen.dynamics.kinematics import (
    ArmOperators,
    LinkOperators,
    LoadOperators,
    TreeOperators,
    grasp_frame,
)
from soagen.dynamics.spatial import (
    bias_force,
    cross,
    dot,
    phi,
    phi_T_times,
    phi_times,
    spatial_inertia,
)
from soagen.dynamics.tree import inverse_mass_times, link_forces, tip_jacobian
from soagen.model.topology import Attachment, Grasp

COMPONENTS = ("wx", "wy", "wz", "vx", "vy", "vz")
GRASP_ROWS = {
    "rigid": COMPONENTS,
    "ball": ("vx", "vy", "vz"),
    "revolute": ("w_gx", "w_gy", "vx", "vy", "vz"),
}
"""Constraint rows of each grasp type (w_gx: relative rotation about the grasp frame's x)."""


@dataclass
class ClosureOperators:
    """All closure rows of a model: G (m x nv), gamma (m), position residual (m).

    ``alignment`` holds, per rigid or revolute grasp, the cosine of the angle between the
    grasped and the wanted orientation (rigid: (trace E - 1)/2; revolute: z_tip . z_G). The
    residual's rotational rows also vanish at a 180-degree flip; alignment tells them apart.
    """

    G: Mat
    gamma: Mat
    residual: Mat
    labels: list[str]
    alignment: Mat | None = None


def tip_acceleration(
    alg: Algebra, tree: TreeOperators, arm: ArmOperators, qdd: Mat | None = None
) -> Mat:
    """Spatial acceleration of an arm's tip point by (2) along its chain.

    With ``qdd=None``: J_dot qd (qdd = 0 and no gravity). With qdd: the tip's acceleration
    with gravity as the base acceleration alpha_0 (22).
    """
    alpha = alg.zeros(6, 1) if qdd is None else tree.alpha_0
    for op in tree.chain(arm.links[-1]):
        alpha = phi_times(alg, op.l, alpha) + op.a
        if qdd is not None and op.H.shape[1]:
            alpha = alpha + op.H @ qdd[op.dofs, :]
    w = arm.links[-1].V[0:3, :]
    return phi_times(alg, arm.l_tip, alpha) + alg.vertcat(
        [alg.zeros(3, 1), cross(alg, w, cross(alg, w, arm.l_tip))]
    )


def _orientation_error(alg: Algebra, R_actual: Mat, R_wanted: Mat) -> Mat:
    """vee(E - E^T) / 2 of E = R_actual^T R_wanted: zero when the frames agree."""
    E = R_actual.T @ R_wanted
    return alg.matrix(
        [[(E[2, 1] - E[1, 2]) / 2], [(E[0, 2] - E[2, 0]) / 2], [(E[1, 0] - E[0, 1]) / 2]]
    )


def grasp_selection(alg: Algebra, kind: str, R_G: Mat) -> Mat:
    """S (rows x 6): the grasp's constraint rows from the rigid 6; F_grasp = S^T lambda."""
    if kind == "rigid":
        return alg.eye(6)
    lin = alg.horzcat([alg.zeros(3, 3), alg.eye(3)])
    if kind == "ball":
        return lin
    ang = alg.horzcat([R_G[:, 0:2].T, alg.zeros(2, 3)])  # b_x, b_y: perpendicular to hinge
    return alg.vertcat([ang, lin])


def grasp_selection_rate(alg: Algebra, kind: str, R_G: Mat, w_load: Mat, w_rel: Mat) -> Mat:
    """S_dot V_rel: the rows' own rate, (w_L x b_j) . (w_tip - w_L) for a revolute grasp."""
    rows = len(GRASP_ROWS[kind])
    if kind != "revolute":
        return alg.zeros(rows, 1)
    rates = [dot(cross(alg, w_load, R_G[:, j]), w_rel) for j in (0, 1)]
    return alg.vertcat([alg.matrix([[rates[0]], [rates[1]]]), alg.zeros(3, 1)])


def orientation_residual(alg: Algebra, kind: str, R_tip: Mat, R_G: Mat) -> list[Mat]:
    """Rotational part of a grasp's position residual: all of it, none, or hinge alignment."""
    if kind == "rigid":
        return [_orientation_error(alg, R_tip, R_G)]
    if kind == "ball":
        return []
    z_tip = R_tip[:, 2]
    return [alg.matrix([[dot(R_G[:, 0], z_tip)], [dot(R_G[:, 1], z_tip)]])]


def closure_operators(
    alg: Algebra, tree: TreeOperators, env: Mapping[str, Sym], arm_index: Mapping[str, int]
) -> ClosureOperators:
    """G, gamma and the position residual of every grasp after each load's first."""
    J_all = tip_jacobian(alg, tree)
    G_rows, gammas, residuals, labels, aligned = [], [], [], [], []
    if not any(len(load.load.grasps) > 1 for load in tree.loads):
        empty = alg.zeros(0, 1)
        return ClosureOperators(alg.zeros(0, tree.nv), empty, empty, [], empty)
    for load in tree.loads:
        c = load.carrier
        arm_1 = tree.arms[c]
        J_1 = J_all[6 * c : 6 * c + 6, :]
        a_1 = tip_acceleration(alg, tree, arm_1)
        for grasp in load.load.grasps[1:]:
            i = arm_index[grasp.arm]
            arm_i = tree.arms[i]
            l = arm_i.p_tip - arm_1.p_tip
            G_i = J_all[6 * i : 6 * i + 6, :] - phi(alg, l) @ J_1  # (19)
            v_rel = arm_i.V_tip[3:6, :] - arm_1.V_tip[3:6, :]
            w_1 = arm_1.V_tip[0:3, :]
            gamma_i = (
                tip_acceleration(alg, tree, arm_i)
                - phi_times(alg, l, a_1)
                - alg.vertcat([alg.zeros(3, 1), cross(alg, w_1, v_rel)])
            )
            R_LT, p_LT = grasp_frame(alg, grasp, env)
            R_G = load.R @ R_LT  # grasp frame in the world, fixed in the load
            position_error = arm_i.p_tip - (load.p + load.R @ p_LT)
            S = grasp_selection(alg, grasp.kind, R_G)
            w_rel = arm_i.V_tip[0:3, :] - w_1
            G_rows.append(S @ G_i)
            gammas.append(S @ gamma_i + grasp_selection_rate(alg, grasp.kind, R_G, w_1, w_rel))
            residuals.append(
                alg.vertcat(
                    [
                        *orientation_residual(alg, grasp.kind, arm_i.R_tip, R_G),
                        position_error,
                    ]
                )
            )
            labels += [f"{load.load.name}.{grasp.arm}.{k}" for k in GRASP_ROWS[grasp.kind]]
            if grasp.kind == "rigid":
                E = arm_i.R_tip.T @ R_G
                aligned.append(alg.matrix([[(E[0, 0] + E[1, 1] + E[2, 2] - 1) / 2]]))
            elif grasp.kind == "revolute":
                aligned.append(alg.matrix([[dot(arm_i.R_tip[:, 2], R_G[:, 2])]]))
    return ClosureOperators(
        alg.vertcat(G_rows),
        alg.vertcat(gammas),
        alg.vertcat(residuals),
        labels,
        alg.vertcat(aligned) if aligned else alg.zeros(0, 1),
    )


def with_pseudo_locks(
    alg: Algebra,
    closure: ClosureOperators,
    pseudo_dofs: Sequence[int],
    names: Sequence[str],
    nv: int,
) -> ClosureOperators:
    """Prepend one row e_k^T qdd = 0 per pseudo joint k: it is held at zero.

    Eliminating these rows with their multipliers is the Schur complement of paper 000
    (15)-(17): qdd = (d1 - d2 d4^-1 d3) T_bar, with the pseudo-joint torques
    T_p = -d4^-1 d3 T_bar = -lambda_lock (the torque that holds each pseudo joint).
    """
    if not pseudo_dofs:
        return closure
    E = alg.zeros(len(pseudo_dofs), nv)
    for i, k in enumerate(pseudo_dofs):
        E[i, k] = 1
    return ClosureOperators(
        alg.vertcat([E, closure.G]),
        alg.vertcat([alg.zeros(len(pseudo_dofs), 1), closure.gamma]),
        closure.residual,
        [f"pseudo.{names[k]}" for k in pseudo_dofs] + closure.labels,
        closure.alignment,
    )


def constrained_forward_dynamics(
    alg: Algebra,
    tree: TreeOperators,
    T: Mat,
    qdd_f: Mat,
    closure: ClosureOperators,
    rows: Sequence[int],
) -> tuple[Mat, Mat]:
    """(qdd, lambda over all rows) by the six steps; only ``rows`` are independent.

    The redundant rows' multipliers are set to zero: they are indeterminate (self-stress).
    """
    G = pick(alg, closure.G, rows=rows)
    alpha_f = G @ qdd_f + pick(alg, closure.gamma, rows=rows)  # step 2
    Minv_GT = inverse_mass_times(alg, tree, G.T)
    Lambda = G @ Minv_GT  # step 3
    lam = alg.solve(Lambda, alpha_f)  # step 4
    qdd = qdd_f - Minv_GT @ lam  # steps 5-6
    lam_all = [alg.constant(0.0) for _ in closure.labels]
    for k, r in enumerate(rows):
        lam_all[r] = lam[k]
    return qdd, alg.matrix([[v] for v in lam_all])


def further_grasp_wrenches(
    alg: Algebra,
    tree: TreeOperators,
    env: Mapping[str, Sym],
    arm_index: Mapping[str, int],
    lam: Mat,
) -> list[tuple[LoadOperators, Grasp, int, Mat]]:
    """(load, grasp, arm index, S_i^T lambda_i) of every grasp after its load's first.

    The grasp's rows' multipliers as a world wrench at its tip (26), in row order.
    """
    out, r = [], 0
    for load in tree.loads:
        for grasp in load.load.grasps[1:]:
            rows = len(GRASP_ROWS[grasp.kind])
            R_LT, _ = grasp_frame(alg, grasp, env)
            S = grasp_selection(alg, grasp.kind, load.R @ R_LT)
            out.append((load, grasp, arm_index[grasp.arm], S.T @ lam[r : r + rows, :]))
            r += rows
    return out


def grasp_wrenches(
    alg: Algebra,
    tree: TreeOperators,
    env: Mapping[str, Sym],
    arm_index: Mapping[str, int],
    qdd: Mat,
    lam: Mat,
    external: Sequence[tuple[Attachment, Point, Mat]] = (),
) -> Mat:
    """Wrench [tau; f] each grasp's tip applies to its load (at the tip, world): 6 x grasps.

    Grasps after the first: S_i^T lambda_i (their rows' multipliers as a world wrench),
    plus s_i (M_L alpha_ti + b_L) where the grasp carries a share s_i of the load in the
    tree. The carrier's: from the load's Newton-Euler equation about t_1 (26)-(27):
    F_t1 = M_L alpha_t1 + b_L - sum_i phi(l_1i)^T F_ti - (force elements on the load).
    """
    further = further_grasp_wrenches(alg, tree, env, arm_index, lam)
    out = []
    for load in tree.loads:
        arm_1 = tree.arms[load.carrier]
        c = load.c - arm_1.p_tip
        M_L = spatial_inertia(alg, load.m, c, load.I_c)
        b_L = bias_force(alg, M_L, load.m, c, arm_1.V_tip[0:3, :])
        F_1 = M_L @ tip_acceleration(alg, tree, arm_1, qdd) + b_L
        for end, at, f in external:
            if end.body == load.load.name:
                F_1 = F_1 - alg.vertcat([cross(alg, at.p - arm_1.p_tip, f), f])
        others = []
        for held, grasp, i, F_i in further:
            if held is not load:
                continue
            arm_i = tree.arms[i]
            if grasp.share:  # its tip also accelerates its share of the load
                c_i = load.c - arm_i.p_tip
                M_i = spatial_inertia(alg, grasp.share * load.m, c_i, grasp.share * load.I_c)
                b_i = bias_force(alg, M_i, grasp.share * load.m, c_i, arm_i.V_tip[0:3, :])
                F_i = F_i + M_i @ tip_acceleration(alg, tree, arm_i, qdd) + b_i
            l = arm_i.p_tip - arm_1.p_tip
            F_1 = F_1 - phi_T_times(alg, l, F_i)
            others.append(F_i)
        out += [F_1, *others]
    return alg.horzcat(out)


def tip_constraint_wrenches(
    alg: Algebra,
    tree: TreeOperators,
    env: Mapping[str, Sym],
    arm_index: Mapping[str, int],
    lam: Mat,
) -> list[Mat]:
    """The wrench each arm's tip applies to its environment in the tree, from lambda.

    A further grasp's tip applies S_i^T lambda_i (its load share included in the tree);
    the carrier's tip receives them through the load: -sum phi(l_1i)^T S_i^T lambda_i.
    Arms that hold nothing apply none.
    """
    F_t = [alg.zeros(6, 1) for _ in tree.arms]
    for load, _, i, F_i in further_grasp_wrenches(alg, tree, env, arm_index, lam):
        F_t[i] = F_t[i] + F_i
        l = tree.arms[i].p_tip - tree.arms[load.carrier].p_tip
        F_t[load.carrier] = F_t[load.carrier] - phi_T_times(alg, l, F_i)
    return F_t


def base_wrenches(
    alg: Algebra,
    tree: TreeOperators,
    qdd: Mat,
    F_t: Sequence[Mat] | None,
    external: Sequence[tuple[Attachment, Point, Mat]] = (),
) -> list[Mat]:
    """Wrench [tau; f] each arm's base passes to its first link (at O_1, world axes).

    By the force recursion (3) over the whole tree at the constrained qdd, with the
    tips' constraint wrenches ``F_t`` (:func:`tip_constraint_wrenches`) and the force
    elements. For a rolling base, f is the ground's contact force.
    """
    on_links = [
        (tree.index(tree.arms[at.arm].links[at.link]), at.p, f)
        for _, at, f in external
        if at.arm is not None and at.link is not None
    ]
    F = link_forces(alg, tree, qdd, F_t, on_links)
    return [F[tree.index(arm.links[0])] for arm in tree.arms]


def heading(wheel: LinkOperators) -> tuple[Sym, Sym]:
    """(cos psi, sin psi) of a rolling wheel's heading: its camber axis h_2 = R_z(psi) e_x."""
    h = wheel.H[0:3, 1]
    return h[0], h[1]


def contact_forces(alg: Algebra, tree: TreeOperators, F_base: Sequence[Mat]) -> Mat:
    """Ground force on each rolling wheel: [longitudinal; lateral; normal] (N), 3 x wheels.

    In the wheel's heading frame: t = [cos psi, sin psi, 0] (rolling direction),
    n = [-sin psi, cos psi, 0] (lateral, left), z (normal, up). f is the force part of the
    base wrench (the contact point transmits no moment: the joint there is spherical).
    """
    cols = []
    for arm, F in zip(tree.arms, F_base, strict=True):
        if arm.arm.rolling is None:
            continue
        c, s_ = heading(arm.links[arm.arm.rolling.wheel])
        f = F[3:6, :]
        cols.append(alg.matrix([[c * f[0] + s_ * f[1]], [-s_ * f[0] + c * f[1]], [f[2]]]))
    return alg.horzcat(cols)


__all__ = [
    "ClosureOperators",
    "base_wrenches",
    "closure_operators",
    "constrained_forward_dynamics",
    "contact_forces",
    "grasp_wrenches",
]
