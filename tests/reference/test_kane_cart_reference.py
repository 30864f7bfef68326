"""Physical checks of the independent Kane's-method cart model (``tests/peers/kane_cart.py``).

These test the reference alone, against statics, energy, symmetry, a hand-derived planar
model and momentum balances computed here with plain numpy kinematics.
Units SI; forces in the heading frame (``H.x`` forward, ``H.y`` left, ``z`` up).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson

from tests.peers import kane_cart as kc

H_DEFAULT = 0.2
M_TOTAL = kc.M_BODY + 2 * kc.M_WHEEL
# The state at which the report to the main developer quotes every output.
QUOTED_STATE = dict(
    x=0.1, y=-0.2, psi=0.3, theta=0.4, phi1=0.5, phi2=-0.6, theta_d=0.7, phi1_d=-0.8, phi2_d=0.9
)
QUOTED_TAU = (0.5, 0.2)

# Measured on this machine (DOP853, rtol = atol = 1e-12):
#   scenario B energy drift: max |E(t) - E(0)| / E(0) = 1.0e-12 over 1.0 s;
#   scenario A |E(t) - E(0) - int P dt| = 1.2e-10 J (Simpson on 3001 samples; E - E(0) ~ 2.9 J);
#   Newton-Euler least-squares residual ~ 3e-14; dE/dt - P ~ 6e-15 W;
#   central-difference momentum rates vs loads (eps = 1e-5): 7e-9 N, 1.7e-8 N m (bound 1e-7).
ENERGY_DRIFT_RTOL = 1e-11
WORK_ATOL = 1e-9
FORCE_ATOL = 1e-12


def _state(**kw: float) -> dict[str, float]:
    state = dict.fromkeys(kc.STATE_NAMES, 0.0)
    state.update(kw)
    return state


def _random_state(rng: np.random.Generator) -> dict[str, float]:
    values = rng.uniform(-1.0, 1.0, len(kc.STATE_NAMES)) * np.array([2, 2, 3, 3, 3, 3, 2, 4, 4])
    return dict(zip(kc.STATE_NAMES, map(float, values), strict=True))


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _momenta(h: float, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Linear momentum and angular momentum about the world origin, by plain numpy kinematics.

    ``s`` is the 9-state; the dependent speeds come from rolling (hand-written here).
    """
    x, y, psi, theta, phi1, phi2, theta_d, phi1_d, phi2_d = s
    r, d = kc.R, kc.D
    v = r * (phi1_d + phi2_d) / 2
    psi_d = r * (phi2_d - phi1_d) / (2 * d)
    ez = np.array([0.0, 0.0, 1.0])
    heading = _rz(psi)
    hy = heading[:, 1]
    o = np.array([x, y, r])
    v_o = v * heading[:, 0]
    body_rot = heading @ _ry(theta)
    bodies = [
        # (mass, position, velocity, rotation, inertia in own axes, angular velocity)
        (
            kc.M_WHEEL,
            o + d * hy,
            v_o + np.cross(psi_d * ez, d * hy),
            heading @ _ry(phi1),
            np.diag([kc.I_WHEEL_DIAM, kc.I_WHEEL_SPIN, kc.I_WHEEL_DIAM]),
            psi_d * ez + phi1_d * hy,
        ),
        (
            kc.M_WHEEL,
            o - d * hy,
            v_o + np.cross(psi_d * ez, -d * hy),
            heading @ _ry(phi2),
            np.diag([kc.I_WHEEL_DIAM, kc.I_WHEEL_SPIN, kc.I_WHEEL_DIAM]),
            psi_d * ez + phi2_d * hy,
        ),
        (
            kc.M_BODY,
            o + h * body_rot[:, 2],
            v_o + np.cross(psi_d * ez + theta_d * hy, h * body_rot[:, 2]),
            body_rot,
            np.diag(kc.I_BODY),
            psi_d * ez + theta_d * hy,
        ),
    ]
    p = np.zeros(3)
    ang = np.zeros(3)
    for m, pos, vel, rot, inertia, omega in bodies:
        p += m * vel
        ang += np.cross(pos, m * vel) + rot @ inertia @ rot.T @ omega
    return p, ang


def _external(h: float, s: np.ndarray, out: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """Resultant of gravity + ground forces and its moment about the world origin."""
    x, y, psi, theta = s[:4]
    r, d = kc.R, kc.D
    heading = _rz(psi)
    hx, hy, ez = heading[:, 0], heading[:, 1], np.array([0.0, 0.0, 1.0])
    o = np.array([x, y, r])
    com_body = o + h * (heading @ _ry(theta))[:, 2]
    force = np.zeros(3)
    moment = np.zeros(3)
    for pos, m in ((o + d * hy, kc.M_WHEEL), (o - d * hy, kc.M_WHEEL), (com_body, kc.M_BODY)):
        weight = -m * kc.G * ez
        force += weight
        moment += np.cross(pos, weight)
    # Equal lateral shares: the difference is a self-stress along P1-P2 with zero moment.
    for sign, f, n in ((1.0, out["F1"], out["N1"]), (-1.0, out["F2"], out["N2"])):
        ground = f * hx + 0.5 * out["L_sum"] * hy + n * ez
        contact = o + sign * d * hy - r * ez
        force += ground
        moment += np.cross(contact, ground)
    return force, moment


# --------------------------------------------------------------------------- statics


def test_rest_upright_static_normal_forces() -> None:
    out = kc.forward(H_DEFAULT, _state(), (0.0, 0.0))
    expected = M_TOTAL * kc.G / 2
    assert expected == pytest.approx(58.86, abs=1e-12)
    assert out["N1"] == pytest.approx(expected, abs=1e-12)
    assert out["N2"] == pytest.approx(expected, abs=1e-12)
    for name in ("theta_dd", "phi1_dd", "phi2_dd", "psi_dd", "x_dd", "y_dd", "F1", "F2", "L_sum"):
        assert abs(out[name]) < 1e-12, name
    # Heading and position do not matter at rest.
    out2 = kc.forward(H_DEFAULT, _state(x=3.0, y=-1.0, psi=2.0, phi1=1.0, phi2=-2.0), (0, 0))
    assert out2["N1"] == pytest.approx(expected, abs=1e-12)
    assert abs(out2["theta_dd"]) < 1e-12


def test_gravity_tips_the_inverted_pendulum_forward() -> None:
    out = kc.forward(H_DEFAULT, _state(theta=0.3), (0.0, 0.0))
    assert out["theta_dd"] > 1.0  # falls further toward +x
    assert out["phi1_dd"] == pytest.approx(out["phi2_dd"], abs=1e-12)


# --------------------------------------------------------------------------- kinematics


def test_rolling_kinematics_signs() -> None:
    """Wheel 1 (left, +y) faster than wheel 2 turns right: psi_d = r (phi2_d - phi1_d) / 2d."""
    rng = np.random.default_rng(7)
    for _ in range(5):
        s = _random_state(rng)
        out = kc.forward(H_DEFAULT, s, (0.0, 0.0))
        v = kc.R * (s["phi1_d"] + s["phi2_d"]) / 2
        assert out["psi_d"] == pytest.approx(kc.R * (s["phi2_d"] - s["phi1_d"]) / (2 * kc.D))
        assert out["x_d"] == pytest.approx(v * math.cos(s["psi"]), abs=1e-14)
        assert out["y_d"] == pytest.approx(v * math.sin(s["psi"]), abs=1e-14)
    out = kc.forward(H_DEFAULT, _state(phi1_d=1.0), (0.0, 0.0))
    assert out["psi_d"] < 0.0
    assert out["x_d"] > 0.0


# --------------------------------------------------------------------------- energy


def test_energy_conserved_without_input_scenario_b() -> None:
    out = kc.simulate(
        H_DEFAULT, _state(theta=0.3), lambda t: (0.0, 0.0), 1.0, np.linspace(0, 1, 101)
    )
    e = out["energy"]
    assert np.max(np.abs(e - e[0])) / abs(e[0]) < ENERGY_DRIFT_RTOL
    # It really moves: the pendulum swings under the axle, the wheels stay on the ground.
    assert np.ptp(out["theta"]) > 3.0
    assert min(out["N1"].min(), out["N2"].min()) > 0.0
    # Straight line: no yaw, no lateral motion.
    assert np.max(np.abs(out["psi"])) < 1e-12
    assert np.max(np.abs(out["y"])) < 1e-12


def test_energy_at_rest_is_potential() -> None:
    e = kc.energy(H_DEFAULT, _state(theta=0.3, x=1.0, psi=0.5))
    expected = kc.G * (2 * kc.M_WHEEL * kc.R + kc.M_BODY * (kc.R + H_DEFAULT * math.cos(0.3)))
    assert e == pytest.approx(expected, rel=1e-14)


def test_energy_rate_equals_actuator_power() -> None:
    rng = np.random.default_rng(3)
    for _ in range(10):
        s = _random_state(rng)
        tau = tuple(rng.uniform(-2.0, 2.0, 2))
        power = kc.actuator_power(s, tau)
        assert kc.energy_rate(H_DEFAULT, s, tau) == pytest.approx(power, abs=1e-9)
    # Sign of the power: tau_i on the wheel about +y, -tau_i on the body.
    s = _state(theta_d=0.5, phi1_d=2.0, phi2_d=1.0)
    assert kc.actuator_power(s, (1.0, 3.0)) == pytest.approx(1.0 * 1.5 + 3.0 * 0.5)


def test_work_of_constant_input_scenario_a() -> None:
    t = np.linspace(0.0, 1.5, 3001)
    tau = (0.5, 0.2)
    out = kc.simulate(H_DEFAULT, _state(theta=0.1), lambda _t: tau, 1.5, t)
    power = tau[0] * (out["phi1_d"] - out["theta_d"]) + tau[1] * (out["phi2_d"] - out["theta_d"])
    work = cumulative_simpson(power, x=t, initial=0.0)
    e = out["energy"]
    assert np.max(np.abs(e - e[0])) > 1.0  # the input does real work
    assert np.max(np.abs(e - e[0] - work)) < WORK_ATOL


# --------------------------------------------------------------------------- symmetry, planar


def _planar_accelerations(h: float, theta: float, theta_d: float, torque: float) -> np.ndarray:
    """Hand-derived straight-line cart: (phi_dd, theta_dd) with phi1 = phi2 = phi, T = tau1+tau2.

    L = 1/2 (M r^2 + 2 I_s) phi_d^2 + m_b r h cos(theta) phi_d theta_d
        + 1/2 (I_yy + m_b h^2) theta_d^2 - m_b g h cos(theta); Q_phi = T, Q_theta = -T.
    """
    r, m_b = kc.R, kc.M_BODY
    mass = np.array(
        [
            [M_TOTAL * r**2 + 2 * kc.I_WHEEL_SPIN, m_b * r * h * math.cos(theta)],
            [m_b * r * h * math.cos(theta), kc.I_BODY[1] + m_b * h**2],
        ]
    )
    rhs = np.array(
        [
            torque + m_b * r * h * math.sin(theta) * theta_d**2,
            -torque + m_b * kc.G * h * math.sin(theta),
        ]
    )
    return np.linalg.solve(mass, rhs)


@pytest.mark.parametrize("h", [0.0, 0.2, 0.35])
def test_symmetric_input_goes_straight_and_matches_planar_model(h: float) -> None:
    rng = np.random.default_rng(11)
    for _ in range(5):
        x, y, psi, theta, phi1, phi2, theta_d, spin = rng.uniform(-3.0, 3.0, 8)
        tau = float(rng.uniform(-2.0, 2.0))
        s = _state(
            x=x, y=y, psi=psi, theta=theta, phi1=phi1, phi2=phi2, theta_d=theta_d,
            phi1_d=spin, phi2_d=spin,
        )  # fmt: skip
        out = kc.forward(h, s, (tau, tau))
        assert abs(out["psi_dd"]) < 1e-12
        assert abs(out["psi_d"]) < 1e-15
        assert out["N1"] == pytest.approx(out["N2"], abs=FORCE_ATOL * 100)
        assert out["F1"] == pytest.approx(out["F2"], abs=FORCE_ATOL * 100)
        assert abs(out["L_sum"]) < 1e-11
        assert out["phi1_dd"] == pytest.approx(out["phi2_dd"], abs=1e-12)
        phi_dd, theta_dd = _planar_accelerations(h, theta, theta_d, 2 * tau)
        assert out["phi1_dd"] == pytest.approx(phi_dd, rel=1e-12, abs=1e-12)
        assert out["theta_dd"] == pytest.approx(theta_dd, rel=1e-12, abs=1e-12)
        # Planar contact forces from the body COM acceleration.
        sin, cos = math.sin(theta), math.cos(theta)
        x_dd = kc.R * phi_dd
        normal = M_TOTAL * kc.G - kc.M_BODY * h * (sin * theta_dd + cos * theta_d**2)
        traction = M_TOTAL * x_dd + kc.M_BODY * h * (cos * theta_dd - sin * theta_d**2)
        assert out["N1"] + out["N2"] == pytest.approx(normal, rel=1e-12)
        assert out["F1"] + out["F2"] == pytest.approx(traction, abs=1e-10)


def test_h0_pitch_has_no_gravity_torque() -> None:
    """COM on the axle: at rest the pitch does not accelerate; only the actuators turn it."""
    for theta in (0.0, 0.3, 1.2, -2.5, math.pi):
        out = kc.forward(0.0, _state(theta=theta, psi=0.4), (0.0, 0.0))
        for name in ("theta_dd", "phi1_dd", "phi2_dd", "psi_dd"):
            assert abs(out[name]) < 1e-12, (theta, name)
        assert out["N1"] == pytest.approx(M_TOTAL * kc.G / 2, abs=1e-12)
        # The pitch is decoupled from the wheels when h = 0: I_yy theta_dd = -(tau1 + tau2).
        out = kc.forward(0.0, _state(theta=theta), (0.7, -0.2))
        assert out["theta_dd"] == pytest.approx(-(0.7 - 0.2) / kc.I_BODY[1], rel=1e-12)
    e0 = kc.energy(0.0, _state())
    assert kc.energy(0.0, _state(theta=1.0)) == pytest.approx(e0, rel=1e-15)


# --------------------------------------------------------------------------- contact forces


def test_wheel_spin_balance_gives_longitudinal_forces() -> None:
    """Axisymmetric wheel: I_s phi_i_dd = tau_i - r F_i (H.y moment about the wheel centre)."""
    rng = np.random.default_rng(5)
    for _ in range(5):
        s = _random_state(rng)
        tau = tuple(rng.uniform(-2.0, 2.0, 2))
        out = kc.forward(H_DEFAULT, s, tau)
        for i in (1, 2):
            expected = (tau[i - 1] - kc.I_WHEEL_SPIN * out[f"phi{i}_dd"]) / kc.R
            assert out[f"F{i}"] == pytest.approx(expected, abs=1e-12)


def test_contact_forces_balance_momentum_rates() -> None:
    """dp/dt and dL_origin/dt (numpy kinematics, central differences) = external loads."""
    rng = np.random.default_rng(9)
    eps = 1e-5
    for _ in range(6):
        s = _random_state(rng)
        tau = tuple(rng.uniform(-2.0, 2.0, 2))
        h = float(rng.uniform(0.0, 0.4))
        out = kc.forward(h, s, tau)
        assert out["ne_residual"] < 1e-11
        state = np.array([s[name] for name in kc.STATE_NAMES])
        accel = [out["theta_dd"], out["phi1_dd"], out["phi2_dd"]]
        rate = np.array([out["x_d"], out["y_d"], out["psi_d"], *state[6:], *accel])
        p_plus, l_plus = _momenta(h, state + eps * rate)
        p_minus, l_minus = _momenta(h, state - eps * rate)
        force, moment = _external(h, state, out)
        np.testing.assert_allclose((p_plus - p_minus) / (2 * eps), force, atol=1e-7)
        np.testing.assert_allclose((l_plus - l_minus) / (2 * eps), moment, atol=1e-7)


def test_self_stress_is_not_reported() -> None:
    out = kc.forward(H_DEFAULT, QUOTED_STATE, QUOTED_TAU)
    assert "L1" not in out and "L2" not in out
    assert set(out) == set(kc.FORWARD_NAMES)
