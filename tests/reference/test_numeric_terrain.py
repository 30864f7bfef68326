"""soagen.reference.numeric / numeric_closure with tire links, a terrain and rolling resistance.

Nothing here uses the symbolic path (soagen.codegen.build / tree / generated). The model under
test (module doc of soagen.reference.numeric, "Rolling bases"): prismatic, massless tire links x, y,
z at the ground contact G, then the wheel rolling without slip on the last tire link;
the vertical tire spring's ground end lifted by the terrain h(x, y); a rolling-resistance
torque on the spin. The references:

* a single wheel on three tire links against Kane's equations built here from the
  wheel's velocities alone (``V_C = v_tire + omega x rho``, ``rho = R_z R_x [0, 0, r]``),
  with the generalized forces written by hand (terrain gradient by hand, the contact rate
  ``G_dot = (h_spin x rho) s``), and the ground force ``m a_C - m g`` (massless tire links);
* hand results: static deflection m g / k; the resistance -f_r N r at s >> s_0; the contact
  forces equal to the tire springs' forces;
* reduction to the rigid rolling wheel: the tire model with its tire joints held at zero
  is the rigid model (exactly), and with its springs (k = 2e5 or 1e9) preloaded by the
  rigid ground force it moves as the rigid model, its tire links at rest;
* energy: conservation without damping and terrain (DOP853, rtol 1e-10), and with a
  terrain dE/dt = T_tire h_dot (the platform's power), by Richardson differences;
* kinematic identities (configuration Jacobian, J = J_pose N, Jdot qd against the flow);
* a two-wheeled cart on tire links (ClosedChainNumeric): closure Jacobian, projection
  over all of q, the KKT accelerations satisfying the acceleration constraint.

Measured on this machine (the tolerances asserted are about 10-100 times these): see the
comment above each test.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from soagen.model.parse import parse_topology
from soagen.reference.numeric import NumericModel
from soagen.reference.numeric_closure import ClosedChainNumeric
from soagen.reference.spatial_np import so3_log

G = 9.81
M_WHEEL, R_WHEEL = 15.0, 0.3
I_WHEEL = (0.45, 0.8, 0.45)
M_CARRIER = 10.0
K_Z, C_Z, K_XY, C_XY = 2e5, 200.0, 1.5e5, 1e3
AMPLITUDE, WAVELENGTH = 0.02, 5.0
TERRAIN = f"{AMPLITUDE}*sin(2*pi*x/{WAVELENGTH})"

_TIRE_LINKS = """
      - {{name: tire_x, joint: {{type: prismatic, axis: [1, 0, 0], stiffness: {kxy},
          damping: {cxy}}}, mass: 0}}
      - {{name: tire_y, joint: {{type: prismatic, axis: [0, 1, 0], stiffness: {kxy},
          damping: {cxy}}}, mass: 0}}
      - {{name: tire_z, joint: {{type: prismatic, axis: [0, 0, 1], stiffness: {kz},
          damping: {cz}, unilateral: true}}, mass: 0}}"""
_WHEEL_LINK = """
      - name: wheel
        joint: {type: spherical, sequence: zxy}
        mass: 15.0
        inertia: {ixx: 0.45, iyy: 0.8, izz: 0.45}"""
_CARRIER_LINK = """
      - name: carrier
        joint: {{type: revolute, axis: [0, 1, 0]}}
        mass: 10.0
        com: [0, {lateral}, 0.4]
        inertia: {{ixx: 0.3, iyy: 0.35, izz: 0.2, ixz: {ixz}}}"""


def wheel_text(
    *,
    tire: bool = True,
    carrier: bool = True,
    terrain: str | None = None,
    resistance: float | None = None,
    speed: float | None = None,
    kz: float = K_Z,
    cz: float = C_Z,
    kxy: float = K_XY,
    cxy: float = C_XY,
    symmetric: bool = False,
) -> str:
    """A wheel (on tire links x, y, z if ``tire``) with a carrier on its axle.

    The carrier's centre of mass is 0.4 m above the axle, 0.05 m to the side unless
    ``symmetric``.
    """
    rolling = [f"radius: {R_WHEEL}"]
    if tire:
        rolling.append("tire: tire_z")
    if terrain is not None:
        rolling.append(f'terrain: "{terrain}"')
    if resistance is not None:
        rolling.append(f"resistance: {resistance}")
    if speed is not None:
        rolling.append(f"resistance_speed: {speed}")
    links = _TIRE_LINKS.format(kz=kz, cz=cz, kxy=kxy, cxy=cxy) if tire else ""
    lateral, ixz = (0.0, 0.0) if symmetric else (0.05, 0.01)
    links += _WHEEL_LINK + (_CARRIER_LINK.format(lateral=lateral, ixz=ixz) if carrier else "")
    return (
        "name: tire_wheel\narms:\n  - name: w\n"
        f"    base: {{rolling: {{{', '.join(rolling)}}}}}\n    links:{links}\n"
    )


@functools.lru_cache(maxsize=32)
def model(**kwargs: object) -> NumericModel:
    return NumericModel(parse_topology(wheel_text(**kwargs), "tire_wheel.yaml"))  # type: ignore[arg-type]


def assert_close(actual: object, expected: object, rtol: float, what: str = "") -> None:
    """``assert_allclose`` with an absolute floor scaled to the size of ``expected``."""
    expected = np.asarray(expected, dtype=float)
    scale = max(1.0, float(np.linalg.norm(expected)))
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale, err_msg=what)


def random_state(
    rng: np.random.Generator, m: NumericModel, pressed: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """A state of the tire wheel: tire deflections of mm (over the terrain), any angles."""
    q = np.zeros(m.nq)
    q[:2] = rng.uniform(-3e-3, 3e-3, 2)
    q[3:6] = rng.uniform(-3, 3), rng.uniform(-0.5, 0.5), rng.uniform(-3, 3)
    q[6 : m.nv] = rng.uniform(-1, 1, m.nv - 6)
    q[m.nv :] = rng.uniform(-3, 3, 2)
    terrain = m.rolling[0].terrain
    h = 0.0 if terrain is None else terrain(*q[m.nv :])[0]
    q[2] = h + (rng.uniform(-8e-3, -2e-3) if pressed else rng.uniform(-8e-3, 8e-3))
    qd = rng.normal(size=m.nv) * np.r_[0.05, 0.05, 0.05, 1, 1, 8, np.ones(m.nv - 6)]
    return q, qd


# --------------------------------------------------------------------------- Kane reference


def _rot(axis: int, angle: sp.Expr) -> sp.Matrix:
    return {0: sp.rot_axis1, 1: sp.rot_axis2, 2: sp.rot_axis3}[axis](angle).T  # active


@functools.lru_cache(maxsize=1)
def _kane_wheel() -> tuple[Callable[..., object], ...]:
    """Kane's equations of the wheel on tire links x, y, z (speeds u = the joint rates).

    ``R = R_z(psi) R_x(phi) R_y(theta)``, ``omega = psi_d e_z + phi_d R_z e_x + theta_d
    R_z R_x e_y``, ``V_C = [xd, yd, zd] + omega x rho``. Returns lambdified mass matrix,
    velocity-product-and-gravity term (``M u_dot + b = Q``) and ``a_C`` pieces.
    """
    q = sp.symbols("q0:6", real=True)
    u = sp.symbols("u0:6", real=True)
    rz, rx, ry = _rot(2, q[3]), _rot(0, q[4]), _rot(1, q[5])
    e = sp.eye(3)
    omega = e[:, 2] * u[3] + rz * e[:, 0] * u[4] + rz * rx * e[:, 1] * u[5]
    rho = rz * rx * sp.Matrix([0, 0, R_WHEEL])
    v_c = sp.Matrix(u[:3]) + omega.cross(rho)
    rot = rz * rx * ry
    inertia = rot * sp.diag(*I_WHEEL) * rot.T
    jv, jw = v_c.jacobian(u), omega.jacobian(u)
    qdot = sp.Matrix(u)  # the contact (x, y) enter neither V_C nor omega
    a_c_bias = v_c.jacobian(q) * qdot  # a_C = jv u_dot + a_c_bias
    alpha_bias = omega.jacobian(q) * qdot
    mass = M_WHEEL * jv.T * jv + jw.T * inertia * jw
    gvec = sp.Matrix([0, 0, -G])
    bias = jv.T * (M_WHEEL * a_c_bias - M_WHEEL * gvec)
    bias += jw.T * (inertia * alpha_bias + omega.cross(inertia * omega))
    h_spin = rz * rx * e[:, 1]
    g_dot = h_spin.cross(rho) * u[5]
    args = [q, u]
    return (
        sp.lambdify(args, mass, "numpy", cse=True),
        sp.lambdify(args, bias, "numpy", cse=True),
        sp.lambdify(args, [jv, a_c_bias], "numpy", cse=True),
        sp.lambdify(args, g_dot, "numpy", cse=True),
    )


def _hand_forces(
    q: np.ndarray, qd: np.ndarray, g_dot: np.ndarray, f_r: float, s0: float
) -> tuple[np.ndarray, float]:
    """Generalized forces by hand (tire springs, terrain, resistance) and T_tire."""
    x = q[6]
    h = AMPLITUDE * math.sin(2 * math.pi * x / WAVELENGTH)
    h_x = AMPLITUDE * 2 * math.pi / WAVELENGTH * math.cos(2 * math.pi * x / WAVELENGTH)
    h_dot = h_x * g_dot[0]
    out = np.zeros(6)
    out[0] = -K_XY * q[0] - C_XY * qd[0]
    out[1] = -K_XY * q[1] - C_XY * qd[1]
    pressed = q[2] - h < 0.0
    n = max(0.0, -K_Z * (q[2] - h) - C_Z * (qd[2] - h_dot)) if pressed else 0.0
    out[2] = n
    s = qd[5]
    out[5] = -f_r * n * R_WHEEL * s / math.sqrt(s * s + s0 * s0)
    return out, n


def test_wheel_on_tire_links_matches_kane() -> None:
    """Forward dynamics, contact rates, tire force and ground force against Kane + hand.

    Measured (20 states, terrain, resistance, damping on): M 2e-16, qdd 1.2e-15, ground
    force 2.5e-15, T_tire 3.5e-15, joint forces 2.7e-15, contact rates 3e-16 relative.
    """
    f_r, s0 = 0.015, 0.1
    m = model(carrier=False, terrain=TERRAIN, resistance=f_r, speed=s0)
    mass, bias, acc, gdot = _kane_wheel()
    rng = np.random.default_rng(1)
    for _ in range(20):
        q, qd = random_state(rng, m)
        qj = list(q[:6])
        g_dot = np.asarray(gdot(qj, list(qd)), dtype=float).ravel()
        assert_close(m.contact_rates(q, qd), g_dot[:2], 1e-13, "G_dot")
        assert abs(g_dot[2]) < 1e-14  # the contact moves on the ground
        forces, n = _hand_forces(q, qd, g_dot, f_r, s0)
        assert_close(m.tire_forces(q, qd)[0, 0], n, 1e-13, "T_tire")
        assert_close(m.joint_forces(q, qd, []), forces, 1e-13, "joint forces")
        mm = np.asarray(mass(qj, list(qd)), dtype=float)
        rhs = forces - np.asarray(bias(qj, list(qd)), dtype=float).ravel()
        udot = np.linalg.solve(mm, rhs)
        assert_close(m.mass_matrix(q), mm, 1e-13, "M")
        assert_close(m.forward_dynamics(q, qd, []), udot, 1e-12, "qdd")
        jv, a_bias = (np.asarray(v, dtype=float) for v in acc(qj, list(qd)))
        f_world = M_WHEEL * (jv @ udot + a_bias.ravel()) - M_WHEEL * np.array([0, 0, -G])
        c, s = math.cos(q[3]), math.sin(q[3])
        expected = [c * f_world[0] + s * f_world[1], -s * f_world[0] + c * f_world[1], f_world[2]]
        assert_close(m.contact_forces(q, qd, [])[:, 0], expected, 1e-12, "ground force")


# --------------------------------------------------------------------------- statics


def test_static_deflection_of_a_level_wheel() -> None:
    """At z = -m g / k (level wheel, carrier upright, at rest) nothing accelerates.

    Measured: qdd 1.1e-15 (m/s^2, rad/s^2), N = m g to 1.2e-16 relative.
    """
    m = model(symmetric=True)
    weight = (M_WHEEL + M_CARRIER) * G
    q = np.zeros(m.nq)
    q[2] = -weight / K_Z
    q[m.nv :] = [0.7, -0.2]
    qd = np.zeros(m.nv)
    assert np.abs(m.forward_dynamics(q, qd, [])).max() < 1e-10
    assert_close(m.tire_forces(q, qd)[0, 0], weight, 1e-14, "N")
    assert_close(m.contact_forces(q, qd, [])[:, 0], [0.0, 0.0, weight], 1e-12, "contact")
    # and the static deflection is the one equilibrium height: found by Newton on z
    z = 0.0
    for _ in range(5):
        q[2] = z
        a = m.forward_dynamics(q, qd, [])[2]
        z -= a / (-K_Z / (M_WHEEL + M_CARRIER))
    assert abs(z + weight / K_Z) < 1e-15


# --------------------------------------------------------------------------- energy


def _rhs(m: NumericModel) -> Callable[[float, np.ndarray], np.ndarray]:
    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        q, qd = y[: m.nq], y[m.nq :]
        return np.concatenate([m.position_rates(q, qd), m.forward_dynamics(q, qd, [])])

    return rhs


def test_energy_conserved_rolling_and_bouncing() -> None:
    """Energy is conserved without damping on flat ground.

    1 s of DOP853 (rtol 1e-10, atol 1e-12): the wheel drops 1 cm onto the ground,
    bounces and rolls. Measured |E - E0| = 3.3e-8 J of 243 J, with
    80 J exchanged between kinetic and potential energy.
    """
    m = model(cz=0.0, cxy=0.0)
    q0 = np.zeros(m.nq)
    q0[:3] = 2e-3, -1e-3, 0.01  # in the air (z > rest: the unilateral tire is unloaded)
    q0[3:7] = 0.3, 0.05, 0.0, 0.1
    qd0 = np.array([0.0, 0.0, 0.0, 0.4, 0.2, 6.0, -0.3])
    sol = solve_ivp(
        _rhs(m),
        (0.0, 1.0),
        np.concatenate([q0, qd0]),
        method="DOP853",
        rtol=1e-10,
        atol=1e-12,
        t_eval=np.linspace(0.0, 1.0, 201),
    )
    assert sol.success
    energies = np.array([sum(m.energy(y[: m.nq], y[m.nq :])) for y in sol.y.T])
    drift = np.abs(energies - energies[0]).max()
    assert drift < 1e-6, drift
    assert sol.y[2].max() > 0.0 > sol.y[2].min()  # it touched down (and lifted off)
    assert np.hypot(*(sol.y[m.nv : m.nq, -1] - q0[m.nv :])) > 1.0  # and rolled


def _energy_rate(m: NumericModel, q: np.ndarray, qd: np.ndarray, tau: object = ()) -> float:
    """dE/dt along the motion: Richardson-extrapolated central differences of E."""
    qdot, qdd = m.position_rates(q, qd), m.forward_dynamics(q, qd, tau)

    def central(h: float) -> float:
        plus = sum(m.energy(q + h * qdot, qd + h * qdd))
        minus = sum(m.energy(q - h * qdot, qd - h * qdd))
        return (plus - minus) / (2 * h)

    h = 1e-4
    return (4 * central(h / 2) - central(h)) / 3


def test_terrain_power() -> None:
    """With a terrain and no damping, dE/dt = T_tire h_dot (the platform's power).

    The platform rising at h_dot under the spring's push T_tire does positive work:
    dE/dt = T zd + dV/dt, V = k (z - z0 - h)^2 / 2, so dV/dt = -T (zd - h_dot). With
    damping and resistance too: + the dampers' powers -c (qd_j - h_dot_j) qd_j + the
    resistance torque times s (h_dot_j: h_dot on the tire joint, else 0).

    Measured (10 states each): 2.7e-10 (undamped) and 2.3e-11 (damped) relative to the
    power scale (|T h_dot| up to ~70 W).
    """
    rng = np.random.default_rng(7)
    m = model(terrain=TERRAIN, cz=0.0, cxy=0.0)
    worst = 0.0
    for _ in range(10):
        q, qd = random_state(rng, m)
        n, _, h_dot = m.tire_forces(q, qd)[0]
        assert n > 0.0
        scale = n * AMPLITUDE * 2 * math.pi / WAVELENGTH * np.linalg.norm(m.contact_rates(q, qd))
        error = abs(_energy_rate(m, q, qd) - n * h_dot)
        worst = max(worst, error / scale)
    assert worst < 1e-8, worst
    f_r, s0 = 0.02, 0.1
    m = model(terrain=TERRAIN, resistance=f_r, speed=s0)
    for _ in range(10):
        q, qd = random_state(rng, m)
        n, h, h_dot = m.tire_forces(q, qd)[0]
        spring = -K_Z * (q[2] - h)
        dampers = -C_XY * qd[0] ** 2 - C_XY * qd[1] ** 2 - C_Z * (qd[2] - h_dot) * qd[2]
        s = qd[5]
        resist = -f_r * n * R_WHEEL * s / math.sqrt(s * s + s0 * s0) * s
        expected = spring * h_dot + dampers + resist
        scale = abs(spring * h_dot) + abs(dampers) + abs(resist)
        assert abs(_energy_rate(m, q, qd) - expected) < 1e-8 * scale


# --------------------------------------------------------------------------- reduction


def _rigid_coordinates(q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rigid wheel's (q, qd) of a tire-wheel state (drop the three tire coordinates)."""
    return q[3:], qd[3:]


def test_tire_model_with_held_tire_is_the_rigid_model() -> None:
    """Tire joints held at zero: the rigid rolling wheel.

    Poses, Jacobians, rate map, M, C, qdd and ground force are the rigid wheel's.
    Measured: 0 (bitwise) for the kinematics, M, C and qdd,
    1.7e-15 relative for the ground force.
    """
    tire, rigid = model(), model(tire=False)
    rng = np.random.default_rng(11)
    for _ in range(10):
        q, qd = random_state(rng, tire)
        q[:3], qd[:3] = 0.0, 0.0
        qr, qdr = _rigid_coordinates(q, qd)
        for (ra, pa), (rb, pb) in zip(tire.body_poses(q)[3:], rigid.body_poses(qr), strict=True):
            assert_close(ra, rb, 1e-14, "R")
            assert_close(pa, pb, 1e-14, "p")
        assert_close(tire.tip_jacobian(q)[:, 3:], rigid.tip_jacobian(qr), 1e-13, "J")
        jp = tire.tip_pose_jacobian(q)
        assert_close(np.delete(jp, [0, 1, 2], axis=1), rigid.tip_pose_jacobian(qr), 1e-13, "Jp")
        assert_close(tire.contact_rates(q, qd), rigid.contact_rates(qr, qdr), 1e-14, "G_dot")
        assert_close(
            tire.tip_bias_accelerations(q, qd), rigid.tip_bias_accelerations(qr, qdr), 1e-13
        )
        m_full = tire.mass_matrix(q)
        assert_close(m_full[3:, 3:], rigid.mass_matrix(qr), 1e-13, "M")
        bias = tire.bias_forces(q, qd)
        assert_close(bias[3:], rigid.bias_forces(qr, qdr), 1e-13, "C")
        qdd_r = rigid.forward_dynamics(qr, qdr, [])
        held = np.linalg.solve(m_full[3:, 3:], tire.joint_forces(q, qd, [])[3:] - bias[3:])
        assert_close(held, qdd_r, 1e-12, "qdd")
        # the tire joints' reaction (massless tire links) is the rigid ground force
        reaction = m_full[:3, 3:] @ qdd_r + bias[:3]
        c, s = math.cos(q[3]), math.sin(q[3])
        rows = [c * reaction[0] + s * reaction[1], -s * reaction[0] + c * reaction[1], reaction[2]]
        f_rigid = rigid.contact_forces(qr, qdr, [])[:, 0]
        assert_close(rows, f_rigid, 1e-12, "ground force")
        qdd = np.concatenate([np.zeros(3), qdd_r])
        assert_close(tire.contact_forces_for_motion(q, qd, qdd, [])[:, 0], f_rigid, 1e-12)


@pytest.mark.parametrize("k", [2e5, 1e9])
def test_preloaded_tire_moves_as_the_rigid_wheel(k: float) -> None:
    """A tire preloaded by the rigid ground force moves as the rigid wheel.

    Springs of stiffness k, q_t = -F / k, tire rates 0: the wheel and carrier
    accelerate exactly as on the rigid wheel and the tire links not at all (on flat
    ground the deflection only translates the wheel, which changes nothing), for soft
    and very stiff tires alike. Measured: 3e-15 relative.
    """
    tire, rigid = model(kz=k, kxy=k, cz=0.0, cxy=0.0), model(tire=False)
    rng = np.random.default_rng(13)
    checked = 0
    for _ in range(10):
        q, qd = random_state(rng, tire)
        qd[:3] = 0.0
        qr, qdr = _rigid_coordinates(q, qd)
        f = rigid.contact_forces(qr, qdr, [])[:, 0]
        if f[2] <= 0.0:  # the rigid wheel would need the ground to pull
            continue
        c, s = math.cos(q[3]), math.sin(q[3])
        q[:3] = -np.array([c * f[0] - s * f[1], s * f[0] + c * f[1], f[2]]) / k
        qdd = tire.forward_dynamics(q, qd, [])
        qdd_r = rigid.forward_dynamics(qr, qdr, [])
        scale = max(1.0, float(np.abs(qdd_r).max()))
        assert np.abs(qdd[3:] - qdd_r).max() < 1e-12 * scale
        assert np.abs(qdd[:3]).max() < 1e-12 * scale
        checked += 1
    assert checked >= 5


# --------------------------------------------------------------------------- resistance


def test_rolling_resistance_at_high_spin() -> None:
    """At s / s_0 = 5e7 the resistance is -f_r N r sign(s) on the spin, nothing else.

    Measured: 2.6e-16 relative.
    """
    f_r, s0 = 0.015, 1e-7
    with_r = model(terrain=TERRAIN, resistance=f_r, speed=s0)
    without = model(terrain=TERRAIN)
    rng = np.random.default_rng(17)
    for sign in (1.0, -1.0, 1.0, -1.0):
        q, qd = random_state(rng, with_r)
        qd[5] = sign * 5.0
        n = with_r.tire_forces(q, qd)[0, 0]
        assert n > 100.0
        delta = with_r.joint_forces(q, qd, []) - without.joint_forces(q, qd, [])
        expected = np.zeros(with_r.nv)
        expected[5] = -sign * f_r * n * R_WHEEL
        np.testing.assert_allclose(delta, expected, rtol=1e-12, atol=1e-12 * abs(expected[5]))
    # in flight (N = 0) there is no resistance; smooth through s = 0
    q, qd = random_state(rng, with_r)
    q[2] = 0.05
    assert with_r.tire_forces(q, qd)[0, 0] == 0.0
    assert np.array_equal(with_r.joint_forces(q, qd, []), without.joint_forces(q, qd, []))


# --------------------------------------------------------------------------- contact forces


def test_contact_forces_are_the_tire_spring_forces() -> None:
    """The ground force is (T_x, T_y, T_tire), heading frame (massless tire links).

    Massless tire links pass their spring-damper forces on unchanged. Measured: 7.7e-16 relative.
    """
    m = model(terrain=TERRAIN, resistance=0.02)
    rng = np.random.default_rng(19)
    for _ in range(10):
        q, qd = random_state(rng, m, pressed=False)
        t = m.joint_forces(q, qd, [])
        assert t[2] == m.tire_forces(q, qd)[0, 0]
        c, s = math.cos(q[3]), math.sin(q[3])
        expected = [c * t[0] + s * t[1], -s * t[0] + c * t[1], t[2]]
        assert_close(m.contact_forces(q, qd, [])[:, 0], expected, 1e-12, "contact force")


# --------------------------------------------------------------------------- kinematics


def _pose_difference(
    plus: tuple[np.ndarray, np.ndarray], minus: tuple[np.ndarray, np.ndarray], h: float
) -> np.ndarray:
    return np.concatenate([so3_log(plus[0] @ minus[0].T), plus[1] - minus[1]]) / (2 * h)


def _flow(
    m: NumericModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, t: float
) -> tuple[np.ndarray, np.ndarray]:
    sol = solve_ivp(
        lambda s, y: m.position_rates(y, qd + s * qdd),
        (0.0, t),
        q,
        method="DOP853",
        rtol=1e-13,
        atol=1e-15,
    )
    return sol.y[:, -1], qd + t * qdd


def test_kinematic_identities() -> None:
    """Kinematic identities of the tire wheel.

    Configuration Jacobian = pose differences, J = J_pose N, no slip relative to the
    tire, Jdot qd = time differences of the tip twist along the exact motion.

    Measured: pose Jacobian 4.6e-11, J = J_pose N 2e-17, no slip 1.5e-16, tip
    acceleration 1.7e-8 (the differences' truncation) relative.
    """
    m = model()
    rng = np.random.default_rng(23)
    for _ in range(3):
        q, qd = random_state(rng, m, pressed=False)
        h = 1e-6
        numeric = np.column_stack(
            [
                _pose_difference(m.tip_poses(q + h * e)[0], m.tip_poses(q - h * e)[0], h)
                for e in np.eye(m.nq)
            ]
        )
        jac_pose = m.tip_pose_jacobian(q)
        assert_close(jac_pose, numeric, 1e-8, "pose Jacobian")
        assert_close(m.tip_jacobian(q), jac_pose @ m.position_rate_map(q), 1e-13, "J = Jp N")
        # the wheel's material point at P' moves with the tire link (its parent)
        kin = m._kinematics(q, qd)
        v = kin.v[3]
        r_w = m.body_poses(q)[3][0]
        assert_close(r_w @ (v[3:] - np.cross(v[:3], kin.rho[3])), qd[:3], 1e-13, "no slip")
        # geometry: C = G + tire offsets + R_z R_x [0, 0, r]
        centre = m.body_poses(q)[3][1]
        g = np.array([q[m.nv], q[m.nv + 1], 0.0])
        ch, sh, cc, sc = math.cos(q[3]), math.sin(q[3]), math.cos(q[4]), math.sin(q[4])
        rho = R_WHEEL * np.array([sh * sc, -ch * sc, cc])
        assert_close(centre, g + q[:3] + rho, 1e-14, "centre")
        qdd = rng.normal(size=m.nv)
        dt = 1e-4
        plus, minus = _flow(m, q, qd, qdd, dt), _flow(m, q, qd, qdd, -dt)
        numeric_acc = (m.tip_velocities(*plus)[0] - m.tip_velocities(*minus)[0]) / (2 * dt)
        exact = m.tip_jacobian(q) @ qdd + m.tip_bias_accelerations(q, qd)[0]
        assert_close(exact, numeric_acc, 1e-6, "tip acceleration")


def test_terrain_gradient_is_exact() -> None:
    """The terrain and its gradient (SymPy, compiled once) against the hand formula.

    With a parameter (overridden) and both coordinates. Measured: ~1e-17 absolute.
    """
    text = wheel_text(terrain="a*sin(2*pi*x/5)*cos(y) + 0.01*x*y**2 + 0.003").replace(
        "name: tire_wheel\n", "name: tire_wheel\nparameters:\n  a: {value: 0.02, unit: m}\n"
    )
    m = NumericModel(parse_topology(text, "t.yaml"), {"a": 0.03})
    terrain = m.rolling[0].terrain
    assert terrain is not None
    rng = np.random.default_rng(29)
    for x, y in rng.uniform(-4, 4, (10, 2)):
        w = 2 * math.pi / 5
        h = 0.03 * math.sin(w * x) * math.cos(y) + 0.01 * x * y**2 + 0.003
        hx = 0.03 * w * math.cos(w * x) * math.cos(y) + 0.01 * y**2
        hy = -0.03 * math.sin(w * x) * math.sin(y) + 0.02 * x * y
        np.testing.assert_allclose(terrain(x, y), [h, hx, hy], rtol=1e-13, atol=1e-16)


# --------------------------------------------------------------------------- closed chain


CART_ARM = """
  - name: {side}
    base: {{rolling: {{radius: 0.25, tire: tz_{side}, terrain: "0.01*sin(x) + 0.005*cos(2*y)",
                      resistance: 0.02}}}}
    links:
      - {{name: tx_{side}, joint: {{type: prismatic, axis: [1, 0, 0], stiffness: 1.5e5,
          damping: 500}}, mass: 0}}
      - {{name: ty_{side}, joint: {{type: prismatic, axis: [0, 1, 0], stiffness: 1.5e5,
          damping: 500}}, mass: 0}}
      - {{name: tz_{side}, joint: {{type: prismatic, axis: [0, 0, 1], stiffness: 2e5,
          damping: 200, unilateral: true}}, mass: 0}}
      - name: wheel_{side}
        joint: {{type: spherical, sequence: zxy}}
        mass: 2.0
        inertia: {{ixx: 0.03125, iyy: 0.0625, izz: 0.03125}}
      - {{name: hub_{side}, joint: {{type: revolute, axis: [0, -1, 0], actuated: true}},
         mass: 0}}"""
CART = (
    "name: tire_cart\narms:"
    + CART_ARM.format(side="left")
    + CART_ARM.format(side="right")
    + """
loads:
  - name: body
    mass: 8.0
    com: [0, 0, 0.2]
    inertia: {ixx: 0.4, iyy: 0.3, izz: 0.25}
    grasps:
      - {arm: left, position: [0, 0.3, 0], share: 0.5}
      - {arm: right, position: [0, -0.3, 0], share: 0.5}
"""
)


@functools.lru_cache(maxsize=1)
def _cart() -> ClosedChainNumeric:
    return ClosedChainNumeric(parse_topology(CART, "tire_cart.yaml"))


def _cart_guess(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A near-closed pose: both wheels heading 0.2, the right one 0.6 m to the right."""
    chain = _cart()
    nv = chain.nv
    q = np.zeros(chain.nq)
    for a, y in ((0, 0.3), (1, -0.3)):
        base = 7 * a
        q[base : base + 3] = 1e-3 * rng.normal(size=3) - [0, 0, 2e-3]
        q[base + 3] = 0.2
        q[base + 5] = rng.uniform(-3, 3)
        q[base + 6] = -q[base + 5] + 0.1  # hub: body pitch 0.1 relative to the ground
        q[nv + 2 * a : nv + 2 * a + 2] = [-math.sin(0.2) * y, math.cos(0.2) * y]
    noise = np.full(chain.nq, 0.02)
    noise[[0, 1, 2, 7, 8, 9]] = 5e-4  # tire deflections stay of mm
    q += rng.normal(size=chain.nq) * noise
    qd = rng.normal(size=nv) * np.tile([0.05, 0.05, 0.05, 0.3, 0.3, 3.0, 1.0], 2)
    return q, qd


def test_cart_on_tires_closure_and_kkt() -> None:
    """Two wheels on tire links hold a body (ClosedChainNumeric).

    Closure Jacobian over all q, projection, KKT accelerations on the acceleration
    constraint, ground forces, consistent energy bookkeeping.

    Measured: closure Jacobian 6.7e-11 relative (finite differences), projection to
    1.6e-14, acceleration residual 1.3e-12 (m/s^2, rad/s^2) on accelerations of ~2e3
    (stiff tires), ground forces = tire spring forces 4e-15 relative, dE/dt = the power
    of the hub torques, the terrain under the tire springs, the dampers and the
    resistance to 2.3e-12 of the power scale (~100 W).
    """
    chain = _cart()
    rng = np.random.default_rng(31)
    assert chain.nq == chain.nv + 4 == 18
    for _ in range(3):
        q0, qd0 = _cart_guess(rng)
        h = 1e-6
        numeric = np.column_stack(
            [
                (chain.closure_residual(q0 + h * e) - chain.closure_residual(q0 - h * e)) / (2 * h)
                for e in np.eye(chain.nq)
            ]
        )
        assert_close(chain.closure_jacobian(q0), numeric, 1e-7, "closure Jacobian")
        q, qd = chain.project_consistent(q0, qd0)
        assert np.abs(chain.closure_residual(q)).max() <= 1e-13
        a_mat = chain.velocity_constraint(q)
        assert np.abs(a_mat @ qd).max() < 1e-12
        assert np.abs(q[chain.nv :] - q0[chain.nv :]).max() > 1e-5  # the contacts moved
        # velocity-level closure = position-level closure along q_dot = N qd
        _, sv, vt = np.linalg.svd(a_mat)
        basis = vt[int(np.sum(sv > 1e-10 * sv[0])) :].T
        assert basis.shape[1] == chain.nv - 6
        rate_map = chain.tree.position_rate_map(q)
        assert np.abs(chain.closure_jacobian(q) @ rate_map @ basis).max() < 1e-12
        tau = rng.normal(size=2)
        qdd, alpha, _ = chain.forward_dynamics(q, qd, tau)
        residual = chain.acceleration_residual(q, qd, qdd, alpha)
        assert np.abs(residual).max() < 1e-10, np.abs(residual).max()
        # the ground forces: with massless tire links, the tire springs' forces, all
        # determinate (the rigid cart's lateral self-stress is gone)
        assert chain.constraint_rank(q) == chain.n_constraints == 12
        assert chain.contact_force_self_stresses(q).shape[0] == 0
        t = chain.tree.joint_forces(q, qd, tau)
        forces = chain.contact_forces(q, qd, tau)
        for k, base in enumerate((0, 7)):
            c, s = math.cos(q[base + 3]), math.sin(q[base + 3])
            tx, ty, tz = t[base : base + 3]
            assert_close(forces[:, k], [c * tx + s * ty, -s * tx + c * ty, tz], 1e-10)
        # energy: dE/dt = tau . hub rates + per wheel the terrain's power on the tire
        # spring, the dampers' and the resistance's
        power, scale = float(tau @ qd[[6, 13]]), abs(float(tau @ qd[[6, 13]]))
        for k, base in enumerate((0, 7)):
            n, h, h_dot = chain.tree.tire_forces(q, qd)[k]
            assert n > 0.0
            xd, yd, zd, s = qd[base], qd[base + 1], qd[base + 2], qd[base + 5]
            terms = [
                -2e5 * (q[base + 2] - h) * h_dot,
                -500.0 * (xd**2 + yd**2) - 200.0 * (zd - h_dot) * zd,
                -0.02 * n * 0.25 * s * s / math.sqrt(s * s + 0.01),
            ]
            power += sum(terms)
            scale += sum(abs(t) for t in terms)
        qdot = chain.tree.position_rates(q, qd)
        qdd = chain.forward_dynamics(q, qd, tau)[0]

        def central(h: float) -> float:
            plus = sum(chain.energy(q + h * qdot, qd + h * qdd))  # noqa: B023
            minus = sum(chain.energy(q - h * qdot, qd - h * qdd))  # noqa: B023
            return (plus - minus) / (2 * h)

        rate = (4 * central(5e-5) - central(1e-4)) / 3
        assert abs(rate - power) < 1e-8 * scale, (rate, power, scale)
