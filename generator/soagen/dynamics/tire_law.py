"""Tire force laws at rolling contacts: the Magic Formula with slip and friction saturation.

A rolling base whose ``rolling.law`` is ``magic_formula`` turns its two horizontal tire
springs (prismatic joints between the contact patch G on the ground and the wheel's
material contact point P' = G + d) into the relaxation element of Pacejka's single
contact point transient tire (Tire and Vehicle Dynamics, 3rd ed., ch. 7). World axes,
SI units; the wheel's heading frame has t = R_z(heading) x (longitudinal) and
n = R_z(heading) y (lateral). For one tire:

* N the vertical tire's normal force (its unilateral spring-damper, terrain included),
  N_f = N for N >= N_0, N_0 / 2 + N^2 / (2 N_0) below (C^1, >= N_0 / 2): the load floor;
* d = A q_h the deflection (A the springs' horizontal axes), (d_t, d_n) its heading-frame
  components; sigma_i = K_i N_f / k the relaxation lengths (K_i N the slip stiffness,
  k the spring rate), s_i = d_i / sigma_i the transient slips (kappa', alpha');
* V_x = t . (P_roll + A qd_h) the forward speed of P' on the ground, |V_x| smoothed to
  sqrt(V_x^2 + v_0^2);
* the patch slides on the ground at v_slide = |V_x| (s_t t + s_n n) (Pacejka's first-order
  relaxation sigma d' + |V_x| d = sigma V_s), so d_dot = A qd_h - v_slide and the contact
  coordinates move at G_dot = P_roll + v_slide;
* the element's linear force f = k d + c d_dot (heading frame) passes through the
  combined Magic Formula (:func:`magic_formula`): u_i = f_i / (C_i mu N_f),
  u = sqrt(u_t^2 + u_n^2 + EPS^2), F_i = mu N sin(C_i atan(u)) u_i / u. Steady
  (d_dot = 0, N >= N_0): F_i = D sin(C_i atan(B_i s_i)) in pure slip, D = mu N,
  B_i = K_i / (C_i D); |F| <= mu N always; F = 0 at N = 0;
* the ground's force on the wheel is -(F_t t + F_n n), entering the springs' DOF as
  A^T of it; the sliding power P_slide = (F_t t + F_n n) . v_slide >= 0 is the friction
  work, P_deflection = (F_t t + F_n n) . d_dot the power into the deflection.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from soagen.dynamics.algebra import Algebra, Mat, Sym, scalar
from soagen.dynamics.joint_forces import spring_damper
from soagen.dynamics.kinematics import ArmOperators, TreeOperators
from soagen.model.topology import Arm, TireLaw, Topology

EPS = 1e-9
"""Regularises the combined slip magnitude u at u = 0 (relative effect ~1e-18)."""


@dataclass
class SlipTire:
    """One slip-tired contact at the symbolic state (world axes unless said).

    ``dofs``: tree DOF of the two horizontal springs; ``axes``: 2 x 2, their horizontal
    axes as columns (A); ``T``: the generalized forces on those DOF (N); ``F``: 2 x 1,
    the ground's horizontal force on the wheel in the heading frame [longitudinal;
    lateral] (N); ``slip``: [kappa'; alpha']; ``slide``: 2 x 1, the patch's sliding
    velocity (m/s); ``d_rate``: 2 x 1, the deflection rate (m/s); ``N``: normal force (N).
    """

    arm: str
    dofs: tuple[int, int]
    axes: Mat
    N: Sym
    F: Mat
    T: Mat
    slip: Mat
    slide: Mat
    d_rate: Mat
    P_slide: Sym
    P_deflection: Sym


def load_floor(alg: Algebra, N: Sym, N_0: Sym) -> Sym:
    """N_f: N for N >= N_0, N_0/2 + N^2/(2 N_0) below (value and slope continuous at N_0)."""
    return alg.if_positive(N - N_0, N, N_0 / 2 + N * N / (2 * N_0))


def magic_formula(
    alg: Algebra, f: tuple[Sym, Sym], N: Sym, N_f: Sym, mu: Sym, C: tuple[Sym, Sym]
) -> tuple[Sym, Sym]:
    """Combined-slip Magic Formula force (N) of the linear tire force ``f`` (N, 2 dirs).

    u_i = f_i / (C_i mu N_f) (= B_i s_i for a steady deflection: B s = k d / (C D)),
    u = |u| (regularised by EPS), F_i = mu N sin(C_i atan(u)) u_i / u: each direction's
    simplified Magic Formula (E = 0) at the combined slip magnitude, along its share.
    """
    fn = alg.functions()
    u = [f[i] / (C[i] * mu * N_f) for i in range(2)]
    size = fn["sqrt"](u[0] * u[0] + u[1] * u[1] + EPS * EPS)
    angle = fn["atan2"](size, alg.constant(1.0))  # atan(u), u > 0
    F_t, F_n = (mu * N * fn["sin"](C[i] * angle) * u[i] / size for i in range(2))
    return F_t, F_n


def _spring_dofs(arm: ArmOperators, names: tuple[str, str]) -> list[tuple[int, Mat]]:
    """(tree DOF, horizontal axis 2 x 1 as a plain list) of the named tire springs."""
    out = []
    for name in names:
        op = next(op for op in arm.links if op.link.joint.name == name)
        out.append((op.dofs.start, op.link.joint.axis))
    return out


def slip_tire(
    alg: Algebra,
    arm_op: ArmOperators,
    q: Mat,
    qd: Mat,
    env: Mapping[str, Sym],
    normal: Sym,
) -> SlipTire:
    """The law of one arm (module doc) at tree coordinates (q, qd); ``normal`` is N."""
    arm: Arm = arm_op.arm
    assert arm.rolling is not None and arm.rolling.law is not None
    law: TireLaw = arm.rolling.law
    fn = alg.functions()
    par = {k: scalar(alg, getattr(law, k), env) for k in
           ("mu", "C_x", "C_y", "K_x", "K_y", "load_floor", "speed_floor")}  # fmt: skip
    springs = _spring_dofs(arm_op, law.springs)
    first = next(op.link.joint for op in arm_op.links if op.link.joint.name == law.springs[0])
    k = scalar(alg, first.stiffness[0], env)
    c = scalar(alg, first.damping[0], env)
    A = alg.matrix([[axis[0] for _, axis in springs], [axis[1] for _, axis in springs]])
    q_h = alg.matrix([[q[dof]] for dof, _ in springs])
    qd_h = alg.matrix([[qd[dof]] for dof, _ in springs])
    wheel = arm_op.links[arm.rolling.wheel]
    assert wheel.P_dot is not None
    psi = q[wheel.dofs.start]
    t = alg.matrix([[fn["cos"](psi)], [fn["sin"](psi)]])
    n = alg.matrix([[-fn["sin"](psi)], [fn["cos"](psi)]])
    heading = alg.horzcat([t, n])  # columns t, n: heading frame -> world (horizontal)
    N_f = load_floor(alg, normal, par["load_floor"])
    d = heading.T @ (A @ q_h)  # deflection [d_t; d_n], heading frame
    v_wheel = A @ qd_h  # the wheel's material point P' on the ground (its slip velocity)
    V_x = (t.T @ (wheel.P_dot[0:2, :] + v_wheel))[0, 0]
    speed = fn["sqrt"](V_x * V_x + par["speed_floor"] * par["speed_floor"])
    slip = alg.matrix([[d[0] * k / (par["K_x"] * N_f)], [d[1] * k / (par["K_y"] * N_f)]])
    slide = heading @ (speed * slip)  # sigma d' + |V_x| d = sigma V_s (Pacejka ch. 7)
    d_rate = heading.T @ (v_wheel - slide)
    f = (k * d[0] + c * d_rate[0], k * d[1] + c * d_rate[1])
    F_t, F_n = magic_formula(alg, f, normal, N_f, par["mu"], (par["C_x"], par["C_y"]))
    on_patch = heading @ alg.matrix([[F_t], [F_n]])  # the element's pull on the patch
    P_slide = (on_patch.T @ slide)[0, 0]
    P_deflection = (on_patch.T @ (v_wheel - slide))[0, 0]
    return SlipTire(
        arm=arm.name,
        dofs=(springs[0][0], springs[1][0]),
        axes=A,
        N=normal,
        F=alg.matrix([[-F_t], [-F_n]]),
        T=-(A.T @ on_patch),
        slip=slip,
        slide=slide,
        d_rate=heading @ d_rate,
        P_slide=P_slide,
        P_deflection=P_deflection,
    )


def slip_tires(
    alg: Algebra,
    topology: Topology,
    tree: TreeOperators,
    q: Mat,
    qd: Mat,
    env: Mapping[str, Sym],
    lifts: Mapping[str, tuple[Sym, Sym]],
) -> list[SlipTire]:
    """Every slip-tired contact's law (arm order), at tree coordinates (q, qd).

    N is the vertical tire joint's spring-damper force on the terrain ``lifts`` (under a
    slip tire sampled at the wheel's contact point P' = G + d, moving with it).
    """
    if not topology.slip_arms:
        return []
    out = []
    for arm_op in tree.arms:
        rolling = arm_op.arm.rolling
        if rolling is None or rolling.law is None:
            continue
        op = next(op for op in arm_op.links if op.link.joint.name == rolling.tire)
        k = op.dofs.start
        h, h_dot = lifts.get(rolling.tire, (0, 0))
        N = spring_damper(alg, op.link.joint, 0, q[k] - h, qd[k] - h_dot, env)
        out.append(slip_tire(alg, arm_op, q, qd, env, N))
    return out
