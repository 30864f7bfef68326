"""An independent Kane's-method model of the two-wheeled cart (``specs/two_wheeled_cart.md``).

Derived from the physical specification only, with :class:`sympy.physics.mechanics.KanesMethod`
and the nonholonomic rolling constraints as velocity constraints. It shares no code with
``soagen`` and is the external reference for the cart.

Units are SI (m, kg, s, rad, N, N m). Frames:

* ``N``: world, x forward, y left, z up; gravity ``g = 9.81`` m/s^2 along ``-N.z``; ground z = 0.
* ``H``: heading frame, ``Rz(psi)`` from ``N``; ``H.y`` is the axle.
* ``B``: body (load), ``Rz(psi) Ry(theta)`` from ``N``; COM at ``h B.z`` from the axle midpoint.
* ``W1``, ``W2``: wheels, ``Rz(psi) Ry(phi_i)`` from ``N`` (absolute spin, not relative to B);
  wheel 1 (left) is centred at ``+d H.y``, wheel 2 (right) at ``-d H.y`` from the axle midpoint.

Coordinates ``q = (x, y, psi, theta, phi1, phi2)`` (``x``, ``y``: world position of the axle
midpoint, which is at height ``r``). Independent speeds ``(theta_d, phi1_d, phi2_d)``;
dependent speeds ``(x_d, y_d, psi_d)`` follow from rolling without slip of the wheel material
point at each contact (longitudinal and lateral; the two lateral conditions coincide, so only
three constraints are independent)::

    v = r (phi1_d + phi2_d) / 2,   psi_d = r (phi2_d - phi1_d) / (2 d),
    x_d = v cos(psi),              y_d = v sin(psi).

(Wheel 1 is on the left, so spinning it faster than wheel 2 turns the cart right: psi_d < 0.)

Actuator ``i`` applies ``tau_i H.y`` to wheel ``i`` and ``-tau_i H.y`` to the body; its power is
``tau_i (phi_i_d - theta_d)``.

The contact forces (ground on wheel ``i`` at its contact point, in ``H``/``N.z`` components
``F_i H.x + L_i H.y + N_i N.z``) are found after the accelerations by Newton-Euler: the spin
(``H.y``) moment balance of each wheel about its centre, the linear momentum balance of the
whole cart and its angular momentum balance about the axle midpoint. These 8 equations in
``(F1, F2, L1 + L2, N1, N2)`` are overdetermined (rank 5); their least-squares residual is a
check of the Kane accelerations against Newton-Euler. ``L1 - L2`` does not enter any of them
(verified symbolically at derivation time): it is a self-stress and is not reported.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp
from sympy.physics import mechanics as me

# Parameters of the specification (exact rationals in the derivation, floats here).
G = 9.81  # m/s^2
R = 0.25  # wheel radius, m
D = 0.3  # half track: wheel centres at y = +-D on the axle, m
M_WHEEL = 2.0  # kg
I_WHEEL_SPIN = 0.0625  # kg m^2, about the wheel's y
I_WHEEL_DIAM = 0.03125  # kg m^2, about each diameter
M_BODY = 8.0  # kg
I_BODY = (0.4, 0.3, 0.25)  # kg m^2, about the body COM in body axes

STATE_NAMES: tuple[str, ...] = (
    "x",
    "y",
    "psi",
    "theta",
    "phi1",
    "phi2",
    "theta_d",
    "phi1_d",
    "phi2_d",
)
FORWARD_NAMES: tuple[str, ...] = (
    "theta_dd",
    "phi1_dd",
    "phi2_dd",
    "psi_d",
    "psi_dd",
    "x_d",
    "y_d",
    "x_dd",
    "y_dd",
    "N1",
    "N2",
    "F1",
    "F2",
    "L_sum",
    "ne_residual",
)

_Fn = Callable[..., list[float]]


@dataclass(frozen=True)
class _Model:
    """Lambdified pieces of the derivation (all take plain floats)."""

    dependent_speeds: _Fn  # (q6, u_ind3) -> [x_d, y_d, psi_d]
    mass_forcing: _Fn  # (q6, u6, tau1, tau2, h) -> 36 entries of M, then 6 of forcing
    newton_euler: _Fn  # (q6, u6, ud6, tau1, tau2, h) -> 40 entries of A (8x5), then 8 of b
    energy: _Fn  # (q6, u_ind3, h) -> [E]
    energy_rate: _Fn  # (q6, u_ind3, ud_ind3, h) -> [dE/dt]


@functools.lru_cache(maxsize=1)
def _derive() -> _Model:
    """Kane's equations of the cart at symbolic ``h``, lambdified with ``math``."""
    t = me.dynamicsymbols._t
    x, y, psi, theta, phi1, phi2 = q = me.dynamicsymbols("x y psi theta phi1 phi2")
    u_th, u_1, u_2, u_x, u_y, u_psi = u = me.dynamicsymbols("u_th u_1 u_2 u_x u_y u_psi")
    u_ind, u_dep = u[:3], u[3:]
    tau1, tau2, h = sp.symbols("tau1 tau2 h", real=True)
    g, r, d = sp.Rational(981, 100), sp.Rational(1, 4), sp.Rational(3, 10)
    m_w, i_ws, i_wd = sp.Integer(2), sp.Rational(1, 16), sp.Rational(1, 32)
    m_b = sp.Integer(8)
    i_bx, i_by, i_bz = sp.Rational(2, 5), sp.Rational(3, 10), sp.Rational(1, 4)

    n_frame = me.ReferenceFrame("N")
    h_frame = n_frame.orientnew("H", "Axis", (psi, n_frame.z))
    b_frame = h_frame.orientnew("B", "Axis", (theta, h_frame.y))
    w1_frame = h_frame.orientnew("W1", "Axis", (phi1, h_frame.y))
    w2_frame = h_frame.orientnew("W2", "Axis", (phi2, h_frame.y))
    h_frame.set_ang_vel(n_frame, u_psi * n_frame.z)
    b_frame.set_ang_vel(h_frame, u_th * h_frame.y)
    w1_frame.set_ang_vel(h_frame, u_1 * h_frame.y)
    w2_frame.set_ang_vel(h_frame, u_2 * h_frame.y)

    origin = me.Point("N_o")
    origin.set_vel(n_frame, 0)
    axle = origin.locatenew("O", x * n_frame.x + y * n_frame.y + r * n_frame.z)
    axle.set_vel(n_frame, u_x * n_frame.x + u_y * n_frame.y)
    c1 = axle.locatenew("C1", d * h_frame.y)
    c2 = axle.locatenew("C2", -d * h_frame.y)
    gb = axle.locatenew("G_b", h * b_frame.z)
    c1.v2pt_theory(axle, n_frame, h_frame)
    c2.v2pt_theory(axle, n_frame, h_frame)
    gb.v2pt_theory(axle, n_frame, b_frame)
    # Wheel material points at the contacts.
    p1 = c1.locatenew("P1", -r * n_frame.z)
    p2 = c2.locatenew("P2", -r * n_frame.z)
    p1.v2pt_theory(c1, n_frame, w1_frame)
    p2.v2pt_theory(c2, n_frame, w2_frame)

    v_p1, v_p2 = p1.vel(n_frame), p2.vel(n_frame)
    lateral_1 = v_p1.dot(h_frame.y)
    lateral_2 = v_p2.dot(h_frame.y)
    if sp.simplify(lateral_1 - lateral_2) != 0:
        raise AssertionError("the two lateral no-slip conditions should coincide")
    constraints = [v_p1.dot(h_frame.x), v_p2.dot(h_frame.x), lateral_1]
    kd_eqs = [qi.diff(t) - ui for qi, ui in zip(q, [u_x, u_y, u_psi, u_th, u_1, u_2], strict=True)]

    wheel1 = me.RigidBody("wheel1", c1, w1_frame, m_w, (me.inertia(w1_frame, i_wd, i_ws, i_wd), c1))
    wheel2 = me.RigidBody("wheel2", c2, w2_frame, m_w, (me.inertia(w2_frame, i_wd, i_ws, i_wd), c2))
    body = me.RigidBody("body", gb, b_frame, m_b, (me.inertia(b_frame, i_bx, i_by, i_bz), gb))
    bodies = [wheel1, wheel2, body]
    loads = [
        (c1, -m_w * g * n_frame.z),
        (c2, -m_w * g * n_frame.z),
        (gb, -m_b * g * n_frame.z),
        (w1_frame, tau1 * h_frame.y),
        (w2_frame, tau2 * h_frame.y),
        (b_frame, -(tau1 + tau2) * h_frame.y),
    ]
    kane = me.KanesMethod(
        n_frame,
        q_ind=list(q),
        u_ind=list(u_ind),
        kd_eqs=kd_eqs,
        u_dependent=list(u_dep),
        velocity_constraints=constraints,
    )
    kane.kanes_equations(bodies, loads)
    mass, forcing = kane.mass_matrix, kane.forcing  # 6x6 in u = (u_ind, u_dep), 6

    # Dependent speeds from the constraints (linear in u).
    cons = sp.Matrix(constraints)
    a_dep = cons.jacobian(u_dep)
    a_ind = cons.jacobian(u_ind)
    dep_solution = sp.simplify(-a_dep.LUsolve(a_ind * sp.Matrix(u_ind)))
    dep_sub = dict(zip(u_dep, dep_solution, strict=True))

    # Plain symbols for lambdify.
    qs = sp.symbols("x y psi theta phi1 phi2", real=True)
    us = sp.symbols("u_th u_1 u_2 u_x u_y u_psi", real=True)
    uds = sp.symbols("ud_th ud_1 ud_2 ud_x ud_y ud_psi", real=True)
    qdot_sub = {qi.diff(t): ui for qi, ui in zip(q, [u_x, u_y, u_psi, u_th, u_1, u_2], strict=True)}
    udot_sub = {ui.diff(t): udi for ui, udi in zip(u, uds, strict=True)}
    plain = dict(zip(q, qs, strict=True)) | dict(zip(u, us, strict=True))

    def to_plain(expr: sp.Expr) -> sp.Expr:
        return me.msubs(me.msubs(me.msubs(expr, udot_sub), qdot_sub), plain)

    # Energy: kinetic (with the dependent speeds eliminated) + gravity potential (zero at z = 0).
    kinetic = sum(bd.kinetic_energy(n_frame) for bd in bodies)
    potential = (m_w + m_w) * g * r + m_b * g * gb.pos_from(origin).dot(n_frame.z)
    energy = me.msubs(kinetic + potential, dep_sub)
    e_rate = sum(energy.diff(qi) * qi.diff(t) for qi in q) + sum(
        energy.diff(ui) * ui.diff(t) for ui in u_ind
    )
    e_rate = me.msubs(e_rate, qdot_sub, dep_sub)
    energy_plain, e_rate_plain = to_plain(energy), to_plain(e_rate)

    # Newton-Euler for the contact forces. Ground on wheel i at P_i: F_i H.x + L_i H.y + N_i N.z,
    # with L_1 = L_sum / 2 + delta, L_2 = L_sum / 2 - delta (delta: the self-stress).
    f1, f2, l_sum, n1, n2, delta = sp.symbols("F1 F2 L_sum N1 N2 delta", real=True)
    ground = [
        f1 * h_frame.x + (l_sum / 2 + delta) * h_frame.y + n1 * n_frame.z,
        f2 * h_frame.x + (l_sum / 2 - delta) * h_frame.y + n2 * n_frame.z,
    ]
    contacts = [p1, p2]

    def euler_rate(bd: me.RigidBody) -> me.Vector:
        """d/dt of the angular momentum about the body's own COM, in N."""
        omega = bd.frame.ang_vel_in(n_frame)
        alpha = bd.frame.ang_acc_in(n_frame)
        inertia = bd.central_inertia
        return inertia.dot(alpha) + omega.cross(inertia.dot(omega))

    rows: list[sp.Expr] = []
    for bd, contact, force, tau in zip(bodies[:2], contacts, ground, (tau1, tau2), strict=True):
        moment = contact.pos_from(bd.masscenter).cross(force) + tau * h_frame.y
        rows.append((euler_rate(bd) - moment).dot(h_frame.y))
    weight = [-bd.mass * g * n_frame.z for bd in bodies]
    momentum_rate = sum((bd.mass * bd.masscenter.acc(n_frame) for bd in bodies), me.Vector(0))
    external = ground[0] + ground[1] + sum(weight, me.Vector(0))
    linear = momentum_rate - external
    rows += [linear.dot(h_frame.x), linear.dot(h_frame.y), linear.dot(n_frame.z)]
    ang_rate = me.Vector(0)
    ext_moment = me.Vector(0)
    for bd, wt in zip(bodies, weight, strict=True):
        arm = bd.masscenter.pos_from(axle)
        ang_rate += euler_rate(bd) + arm.cross(bd.mass * bd.masscenter.acc(n_frame))
        ext_moment += arm.cross(wt)
    for contact, force in zip(contacts, ground, strict=True):
        ext_moment += contact.pos_from(axle).cross(force)
    angular = ang_rate - ext_moment
    rows += [angular.dot(h_frame.x), angular.dot(h_frame.y), angular.dot(n_frame.z)]
    ne = sp.Matrix([to_plain(row) for row in rows])
    unknowns = [f1, f2, l_sum, n1, n2]
    if any(sp.simplify(entry) != 0 for entry in ne.jacobian([delta])):
        raise AssertionError("L1 - L2 should not enter the Newton-Euler balances")
    ne = ne.subs(delta, 0)
    a_ne = ne.jacobian(unknowns)
    b_ne = -ne.subs(dict.fromkeys(unknowns, 0))

    mass_plain = to_plain(mass)
    forcing_plain = to_plain(forcing)
    dep_plain = [to_plain(e) for e in dep_solution]
    for expr in (*mass_plain, *forcing_plain, *a_ne, *b_ne, energy_plain, e_rate_plain):
        if expr.atoms(sp.Derivative) or expr.atoms(sp.core.function.AppliedUndef):
            raise AssertionError(f"time functions left in {expr}")

    qa, ua, ui_a, uda = list(qs), list(us), list(us[:3]), list(uds)

    def lam(args: Sequence[object], exprs: Sequence[sp.Expr]) -> _Fn:
        return sp.lambdify(args, list(exprs), modules="math", cse=True)

    return _Model(
        dependent_speeds=lam([qa, ui_a], dep_plain),
        mass_forcing=lam([qa, ua, tau1, tau2, h], [*mass_plain, *forcing_plain]),
        newton_euler=lam([qa, ua, uda, tau1, tau2, h], [*a_ne, *b_ne]),
        energy=lam([qa, ui_a, h], [energy_plain]),
        energy_rate=lam([qa, ui_a, list(uds[:3]), h], [e_rate_plain]),
    )


def _split(state: Mapping[str, float] | Sequence[float]) -> tuple[list[float], list[float]]:
    """``(q, u_ind)`` from a state dict (keys :data:`STATE_NAMES`) or a 9-sequence."""
    if isinstance(state, Mapping):
        values = [float(state[name]) for name in STATE_NAMES]
    else:
        values = [float(v) for v in state]
        if len(values) != len(STATE_NAMES):
            raise ValueError(f"state needs {len(STATE_NAMES)} entries, got {len(values)}")
    return values[:6], values[6:]


def model_coordinates(
    state: Mapping[str, float] | Sequence[float],
) -> tuple[np.ndarray, np.ndarray]:
    """(q, qd) of examples/two_wheeled_cart.yaml at this physical state (a test helper).

    Per wheel i the rolling contact's (heading, camber, spin) = (psi, 0, phi_i) and the hub
    joint, which turns the body about -y: hub_i = phi_i - theta; then the contact points,
    wheel 1 (left) at (x - D sin psi, y + D cos psi), wheel 2 at (x + D sin psi,
    y - D cos psi). qd likewise, with psi_d = R (phi2_d - phi1_d) / (2 D).
    """
    (x, y, psi, theta, phi1, phi2), (theta_d, phi1_d, phi2_d) = _split(state)
    psi_d = R * (phi2_d - phi1_d) / (2 * D)
    c, s = math.cos(psi), math.sin(psi)
    q = [psi, 0.0, phi1, phi1 - theta, psi, 0.0, phi2, phi2 - theta,
         x - D * s, y + D * c, x + D * s, y - D * c]  # fmt: skip
    qd = [psi_d, 0.0, phi1_d, phi1_d - theta_d, psi_d, 0.0, phi2_d, phi2_d - theta_d]
    return np.array(q), np.array(qd)


def _accelerations(
    model: _Model, h: float, q: list[float], u_ind: list[float], tau: Sequence[float]
) -> tuple[list[float], np.ndarray]:
    """All six speeds ``(theta_d, phi1_d, phi2_d, x_d, y_d, psi_d)`` and their derivatives."""
    u = u_ind + model.dependent_speeds(q, u_ind)
    flat = model.mass_forcing(q, u, float(tau[0]), float(tau[1]), float(h))
    mass = np.array(flat[:36]).reshape(6, 6)
    udot = np.linalg.solve(mass, np.array(flat[36:]))
    return u, udot


def forward(
    h: float, state: Mapping[str, float] | Sequence[float], tau: Sequence[float]
) -> dict[str, float]:
    """Forward dynamics and contact forces of the cart.

    ``h`` is the body COM height above the axle in body axes (m). ``state`` has the keys of
    :data:`STATE_NAMES` (m, rad, rad/s) or is a 9-sequence in that order; ``tau = (tau1, tau2)``
    (N m). Returns floats: ``theta_dd``, ``phi1_dd``, ``phi2_dd``, ``psi_dd`` (rad/s^2),
    ``psi_d`` (rad/s), ``x_d``, ``y_d`` (m/s), ``x_dd``, ``y_dd`` (m/s^2, world frame), the
    ground forces on the wheels in the heading frame (N): ``N1``, ``N2`` (normal, +z),
    ``F1``, ``F2`` (longitudinal, +H.x), ``L_sum`` (sum of the lateral forces along +H.y; the
    individual lateral forces are a self-stress and indeterminate), and ``ne_residual`` (N or
    N m: the norm of the residual of the overdetermined Newton-Euler balances, ~1e-13).
    """
    model = _derive()
    q, u_ind = _split(state)
    u, udot = _accelerations(model, h, q, u_ind, tau)
    flat = model.newton_euler(q, u, list(udot), float(tau[0]), float(tau[1]), float(h))
    a_ne = np.array(flat[:40]).reshape(8, 5)
    b_ne = np.array(flat[40:])
    forces, *_ = np.linalg.lstsq(a_ne, b_ne, rcond=None)
    residual = float(np.linalg.norm(a_ne @ forces - b_ne))
    return {
        "theta_dd": float(udot[0]),
        "phi1_dd": float(udot[1]),
        "phi2_dd": float(udot[2]),
        "psi_d": float(u[5]),
        "psi_dd": float(udot[5]),
        "x_d": float(u[3]),
        "y_d": float(u[4]),
        "x_dd": float(udot[3]),
        "y_dd": float(udot[4]),
        "F1": float(forces[0]),
        "F2": float(forces[1]),
        "L_sum": float(forces[2]),
        "N1": float(forces[3]),
        "N2": float(forces[4]),
        "ne_residual": residual,
    }


def energy(h: float, state: Mapping[str, float] | Sequence[float]) -> float:
    """Total kinetic + gravity potential energy (J), potential zero at the ground z = 0."""
    q, u_ind = _split(state)
    return float(_derive().energy(q, u_ind, float(h))[0])


def energy_rate(
    h: float, state: Mapping[str, float] | Sequence[float], tau: Sequence[float]
) -> float:
    """Exact ``dE/dt`` (W) along the motion, from the symbolic gradient of :func:`energy`."""
    model = _derive()
    q, u_ind = _split(state)
    _, udot = _accelerations(model, h, q, u_ind, tau)
    return float(model.energy_rate(q, u_ind, list(udot[:3]), float(h))[0])


def actuator_power(state: Mapping[str, float] | Sequence[float], tau: Sequence[float]) -> float:
    """Power of the two actuators (W): ``sum_i tau_i (phi_i_d - theta_d)``."""
    _, (theta_d, phi1_d, phi2_d) = _split(state)
    return float(tau[0]) * (phi1_d - theta_d) + float(tau[1]) * (phi2_d - theta_d)


def simulate(
    h: float,
    state0: Mapping[str, float] | Sequence[float],
    tau_fn: Callable[[float], Sequence[float]],
    t_end: float,
    t_eval: Sequence[float] | np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Integrate the cart from ``state0`` over ``[0, t_end]`` s (DOP853, rtol = atol = 1e-12).

    The ODE state is ``[x, y, psi, theta, phi1, phi2, theta_d, phi1_d, phi2_d]``;
    ``tau_fn(t) -> (tau1, tau2)`` in N m. Returns arrays at ``t_eval`` (the solver's own steps
    if ``None``): ``t``, every name of :data:`STATE_NAMES`, ``energy`` (J) and every output
    of :func:`forward` except ``ne_residual``.
    """
    model = _derive()
    q0, u0 = _split(state0)

    def rhs(t: float, s: np.ndarray) -> list[float]:
        q, u_ind = list(s[:6]), list(s[6:])
        u, udot = _accelerations(model, h, q, u_ind, tau_fn(t))
        return [u[3], u[4], u[5], u[0], u[1], u[2], udot[0], udot[1], udot[2]]

    sol = solve_ivp(
        rhs,
        (0.0, float(t_end)),
        q0 + u0,
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        t_eval=None if t_eval is None else np.asarray(t_eval, dtype=float),
    )
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    out: dict[str, np.ndarray] = {"t": sol.t}
    for i, name in enumerate(STATE_NAMES):
        out[name] = sol.y[i]
    samples = [forward(h, sol.y[:, k], tau_fn(t)) for k, t in enumerate(sol.t)]
    for name in FORWARD_NAMES[:-1]:
        out[name] = np.array([s[name] for s in samples])
    out["energy"] = np.array([energy(h, sol.y[:, k]) for k in range(sol.t.size)])
    return out


__all__ = [
    "FORWARD_NAMES",
    "STATE_NAMES",
    "actuator_power",
    "energy",
    "energy_rate",
    "forward",
    "simulate",
]
