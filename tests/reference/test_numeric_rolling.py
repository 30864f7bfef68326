"""soagen.reference's numeric and numeric_closure on rolling bases, against references built here.

Nothing here uses the symbolic path (soagen.codegen.build / tree / generated). The references:

* a single rolling disc (``DISC``: the ``rolling_disc`` block of docs/topology.md) against
  Kane's equations derived below with ``sympy.physics.mechanics`` from the disc's
  velocities alone (the contact's material point at rest, the centre's velocity ``omega x
  r L.z``, its acceleration by sympy's time differentiation), with the contact force from
  Newton's law ``m a_C - m g``; and against hand results (steady straight rolling and
  spinning upright in place: zero accelerations and normal force m g; the contact material
  point accelerating at ``r s^2`` towards the centre);
* the two-wheeled cart (examples/two_wheeled_cart.yaml) through ClosedChainNumeric against
  the independent Kane model tests/peers/kane_cart.py, with the state mapping of
  :func:`kane_cart.model_coordinates`;
* kinematic identities: the configuration Jacobian against finite differences of the
  poses, the velocity Jacobian against it times the rate map, the bias accelerations
  against time differences along the exact (integrated) motion, energy conservation.

Measured on this machine (the tolerances asserted are about 10-100 times these):

* disc vs sympy Kane (20 states): accelerations and contact forces
  agree to ~1e-15 relative;
* cart vs kane_cart, 20 random states: theta_dd, phi_i_dd, psi_dd, N_i, F_i, L_sum and the
  energy agree to ~1e-14 relative (asserted 1e-9);
* energy over 1 s (DOP853, rtol = atol = 1e-12): disc |E - E0| = 3.6e-12 J of 14.6 J;
  cart (ClosedChainNumeric, no projection) 1.2e-10 J of 46.9 J with ~31 J exchanged between
  kinetic and potential energy, closure residual and velocity constraint drift 1e-14;
* the cart at rest upright: both normal forces 58.86 N to 7e-15 N (asserted 1e-12 rel).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp
from sympy.physics import mechanics as me

from soagen.model.parse import load_topology, parse_topology
from soagen.reference.numeric import NumericModel
from soagen.reference.numeric_closure import ClosedChainNumeric
from soagen.reference.spatial_np import so3_log
from tests.peers import kane_cart as kc

ROOT = Path(__file__).resolve().parents[2]
G = 9.81
DISC_MASS, DISC_RADIUS = 2.0, 0.3
DISC_INERTIA = (0.045, 0.09, 0.045)  # thin disc m r^2 / 4 (diameters), m r^2 / 2 (axle)
DISC = """
name: rolling_disc
arms:
  - name: disc
    base: {rolling: {radius: 0.3}}
    links:
      - name: wheel
        joint: {type: spherical, sequence: zxy}
        mass: 2.0
        inertia: {ixx: 0.045, iyy: 0.09, izz: 0.045}
"""
# The disc with its tip at the wheel's material contact point when the spin angle is 0.
DISC_PROBE = DISC.replace("rolling_disc", "disc_probe") + "    tip: {position: [0, 0, -0.3]}\n"
# A disc with a pendulum on its axle: once as a link of the tree, once as a load.
_PENDULUM_ARM = """
name: {name}
arms:
  - name: disc
    base: {{rolling: {{radius: 0.3}}}}
    links:
      - name: wheel
        joint: {{type: spherical, sequence: zxy, damping: [0, 0, 0.05]}}
        mass: 2.0
        inertia: {{ixx: 0.045, iyy: 0.09, izz: 0.045}}
      - name: axle
        joint: {{type: revolute, axis: [0, -1, 0], actuated: true}}
        mass: {mass}
        com: {com}
        inertia: {inertia}
"""
PENDULUM_TREE = _PENDULUM_ARM.format(
    name="disc_pendulum_tree",
    mass=1.5,
    com="[0.02, 0.01, -0.15]",
    inertia="{ixx: 0.02, iyy: 0.025, izz: 0.01, ixz: 0.002}",
)
PENDULUM_LOAD = _PENDULUM_ARM.format(
    name="disc_pendulum_load", mass=0, com="[0, 0, 0]", inertia="{ixx: 0, iyy: 0, izz: 0}"
) + (
    "loads:\n"
    "  - {name: bob, mass: 1.5, com: [0.02, 0.01, -0.15],\n"
    "     inertia: {ixx: 0.02, iyy: 0.025, izz: 0.01, ixz: 0.002}, grasps: [{arm: disc}]}\n"
)
TEXT_IDS = ["disc_zxy", "disc_pendulum"]
CART = ROOT / "examples" / "two_wheeled_cart.yaml"
CART_H = 0.2  # the example's default
CART_RTOL = 1e-9


def assert_close(actual: object, expected: object, rtol: float, what: str = "") -> None:
    """``assert_allclose`` with an absolute floor scaled to the size of ``expected``."""
    expected = np.asarray(expected, dtype=float)
    scale = max(1.0, float(np.linalg.norm(expected)))
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale, err_msg=what)


def _disc(text: str = DISC) -> NumericModel:
    return NumericModel(parse_topology(text))


def _random_disc_state(rng: np.random.Generator, nq: int) -> tuple[np.ndarray, np.ndarray]:
    q = np.concatenate([rng.uniform(-3, 3, 1), rng.uniform(-1.0, 1.0, 1), rng.uniform(-3, 3, 1)])
    q = np.concatenate([q, rng.uniform(-2, 2, nq - 3)])
    return q, rng.normal(size=3) * np.array([1.0, 1.0, 5.0])


# --------------------------------------------------------------------------- the Kane disc


@functools.lru_cache(maxsize=2)
def _kane_disc(sequence: str) -> tuple[Callable[..., list[float]], ...]:
    """Kane's equations of a rolling disc in its angles (heading, camber, spin).

    Frames: ``Y = Rz(q1) N``, ``L = R_b(q2) Y``, ``W = R_c(q3) L`` (``b``, ``c`` the 2nd and
    3rd letters of ``sequence``); the contact's material point ``P`` is at rest, the
    centre is ``P + r L.z`` with velocity ``omega_W x r L.z``. Speeds ``u = q_dot``.
    Returns lambdified ``(M(q, u) entries, forcing(q, u), ground force(q, u, u_dot))``;
    the force is ``m a_C + m g N.z`` in ``(Y.x, Y.y, N.z)`` components.
    """
    t = me.dynamicsymbols._t
    q = me.dynamicsymbols("q1:4")
    u = me.dynamicsymbols("u1:4")
    n = me.ReferenceFrame("N")
    yaw = n.orientnew("Y", "Axis", (q[0], n.z))
    lean = yaw.orientnew("L", "Axis", (q[1], getattr(yaw, sequence[1])))
    wheel = lean.orientnew("W", "Axis", (q[2], getattr(lean, sequence[2])))
    contact = me.Point("P")
    contact.set_vel(n, 0)
    centre = contact.locatenew("C", DISC_RADIUS * lean.z)
    centre.v2pt_theory(contact, n, wheel)
    inertia = {"zxy": DISC_INERTIA}[sequence]
    disc = me.RigidBody("disc", centre, wheel, DISC_MASS, (me.inertia(wheel, *inertia), centre))
    kane = me.KanesMethod(
        n,
        q_ind=list(q),
        u_ind=list(u),
        kd_eqs=[qi.diff(t) - ui for qi, ui in zip(q, u, strict=True)],
    )
    kane.kanes_equations([disc], [(centre, -DISC_MASS * G * n.z)])
    qs, us, uds = sp.symbols("q1:4"), sp.symbols("u1:4"), sp.symbols("ud1:4")
    second = {qi.diff(t, 2): v for qi, v in zip(q, uds, strict=True)}
    second |= {ui.diff(t): v for ui, v in zip(u, uds, strict=True)}
    first = {qi.diff(t): ui for qi, ui in zip(q, u, strict=True)}
    plain = dict(zip(q, qs, strict=True)) | dict(zip(u, us, strict=True))

    def to_plain(expr: sp.Expr) -> sp.Expr:
        return me.msubs(me.msubs(me.msubs(expr, second), first), plain)

    force = DISC_MASS * centre.acc(n) + DISC_MASS * G * n.z
    rows = [to_plain(force.dot(axis)) for axis in (yaw.x, yaw.y, n.z)]
    return (
        sp.lambdify([qs, us], list(to_plain(kane.mass_matrix)), "math", cse=True),
        sp.lambdify([qs, us], list(to_plain(kane.forcing)), "math", cse=True),
        sp.lambdify([qs, us, uds], rows, "math", cse=True),
    )


def _kane_disc_forward(
    sequence: str, angles: np.ndarray, rates: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    mass, forcing, force = _kane_disc(sequence)
    m = np.array(mass(list(angles), list(rates)), dtype=float).reshape(3, 3)
    udot = np.linalg.solve(m, np.array(forcing(list(angles), list(rates)), dtype=float))
    return udot, np.array(force(list(angles), list(rates), list(udot)), dtype=float)


@pytest.mark.parametrize(("sequence", "text"), [("zxy", DISC)], ids=["zxy"])
def test_disc_matches_kane(sequence: str, text: str) -> None:
    """Accelerations and the ground force at random states, camber within +-1 rad."""
    model = _disc(text)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q, qd = _random_disc_state(rng, model.nq)
        qdd_ref, force_ref = _kane_disc_forward(sequence, q[:3], qd)
        assert_close(model.forward_dynamics(q, qd, []), qdd_ref, 1e-12, "qdd")
        assert_close(model.contact_forces(q, qd, [])[:, 0], force_ref, 1e-12, "contact force")
        # the contact point's position does not enter the dynamics
        q2 = q.copy()
        q2[3:] += rng.normal(size=2)
        assert_close(model.forward_dynamics(q2, qd, []), qdd_ref, 1e-12, "qdd, moved")


@pytest.mark.parametrize("heading", [0.0, 0.7, -2.0])
def test_disc_steady_straight_rolling_by_hand(heading: float) -> None:
    """Upright, rolling straight at spin rate s: nothing accelerates; N = m g, no friction.

    The contact point moves at r s along the heading; the material point at the contact
    is at rest and accelerates at r s^2 towards the centre (straight up), not zero.
    """
    spin = 6.0
    model = _disc(DISC_PROBE)
    q = np.array([heading, 0.0, 0.0, 0.4, -0.2])  # spin angle 0: the tip is the contact
    qd = np.array([0.0, 0.0, spin])
    assert_close(model.forward_dynamics(q, qd, []), np.zeros(3), 1e-13, "qdd")
    assert_close(model.contact_forces(q, qd, [])[:, 0], [0.0, 0.0, DISC_MASS * G], 1e-13, "force")
    along = np.array([math.cos(heading), math.sin(heading)])
    assert_close(model.contact_rates(q, qd), DISC_RADIUS * spin * along, 1e-14, "P_dot")
    twist = model.tip_velocities(q, qd)[0]
    assert_close(twist[3:], np.zeros(3), 1e-14, "material point at rest")
    assert_close(twist[:3], spin * np.array([-math.sin(heading), math.cos(heading), 0]), 1e-14)
    acc = model.tip_bias_accelerations(q, qd)[0]  # qdd = 0 here
    assert_close(acc, [0, 0, 0, 0, 0, DISC_RADIUS * spin**2], 1e-13, "contact acceleration")


def test_disc_spinning_upright_in_place_by_hand() -> None:
    """Upright, turning about the vertical only: the contact point stays, N = m g."""
    model = _disc()
    q, qd = np.array([0.3, 0.0, 1.1, 0.5, 0.5]), np.array([4.0, 0.0, 0.0])
    assert_close(model.forward_dynamics(q, qd, []), np.zeros(3), 1e-13, "qdd")
    assert_close(model.contact_forces(q, qd, [])[:, 0], [0, 0, DISC_MASS * G], 1e-13, "force")
    assert_close(model.contact_rates(q, qd), np.zeros(2), 1e-14, "P_dot")


# --------------------------------------------------------------------------- kinematics


def _pose_difference(
    plus: tuple[np.ndarray, np.ndarray], minus: tuple[np.ndarray, np.ndarray], h: float
) -> np.ndarray:
    return np.concatenate([so3_log(plus[0] @ minus[0].T), plus[1] - minus[1]]) / (2 * h)


@pytest.mark.parametrize("text", [DISC, PENDULUM_TREE], ids=TEXT_IDS)
def test_pose_jacobian_rate_map_and_velocity_jacobian(text: str) -> None:
    """``tip_pose_jacobian`` is the pose derivative; ``J = J_pose N``; no-slip holds."""
    model = _disc(text)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd = _random_disc_state(rng, model.nq)
        qd = np.concatenate([qd, rng.normal(size=model.nv - 3)])
        h = 1e-6
        numeric = np.column_stack(
            [
                _pose_difference(model.tip_poses(q + h * e)[0], model.tip_poses(q - h * e)[0], h)
                for e in np.eye(model.nq)
            ]
        )
        jac_pose = model.tip_pose_jacobian(q)
        assert_close(jac_pose, numeric, 1e-8, "pose Jacobian")
        rate_map = model.position_rate_map(q)
        assert_close(model.tip_jacobian(q), jac_pose @ rate_map, 1e-13, "J = J_pose N")
        assert_close(model.position_rates(q, qd), rate_map @ qd, 1e-14, "q_dot")
        # the wheel's material point at the contact has zero velocity
        kin = model._kinematics(q, qd)
        v = kin.v[0]
        assert_close(v[3:] - np.cross(v[:3], kin.rho[0]), np.zeros(3), 1e-13, "no slip")
        # the centre is the contact point plus rho, radius r from the ground
        _, centre = model.body_poses(q)[0]
        contact = np.array([q[model.nv], q[model.nv + 1], model.bodies[0].ground])
        assert abs(np.linalg.norm(centre - contact) - DISC_RADIUS) < 1e-14


def _flow(
    model: NumericModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, t: float
) -> tuple[np.ndarray, np.ndarray]:
    """The configuration after time t with constant ``qdd`` (exact q_dot = N(q) qd(t))."""
    sol = solve_ivp(
        lambda s, y: model.position_rates(y, qd + s * qdd),
        (0.0, t),
        q,
        method="DOP853",
        rtol=1e-13,
        atol=1e-15,
    )
    return sol.y[:, -1], qd + t * qdd


@pytest.mark.parametrize("text", [DISC, PENDULUM_TREE], ids=TEXT_IDS)
def test_tip_accelerations_are_the_time_derivative(text: str) -> None:
    """``J qdd + Jdot qd`` against central time differences of the tip twist."""
    model = _disc(text)
    rng = np.random.default_rng(5)
    for _ in range(3):
        q, qd = _random_disc_state(rng, model.nq)
        qd = np.concatenate([qd, rng.normal(size=model.nv - 3)])
        qdd = rng.normal(size=model.nv)
        h = 1e-4
        plus, minus = _flow(model, q, qd, qdd, h), _flow(model, q, qd, qdd, -h)
        # [omega; v_tip]: the tip point's own velocity, so its derivative is classical
        twist_plus, twist_minus = (model.tip_velocities(*s)[0] for s in (plus, minus))
        numeric = (twist_plus - twist_minus) / (2 * h)
        exact = model.tip_jacobian(q) @ qdd + model.tip_bias_accelerations(q, qd)[0]
        assert_close(exact, numeric, 1e-6, "tip acceleration")


def _centres_of_mass(model: NumericModel, q: np.ndarray) -> list[np.ndarray]:
    return [p + r @ b.com for b, (r, p) in zip(model.bodies, model.body_poses(q), strict=True)]


def _momentum_rate(
    model: NumericModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, h: float
) -> np.ndarray:
    """``sum m a_com`` by second central differences (step h) along the exact motion."""
    plus, minus = _flow(model, q, qd, qdd, h)[0], _flow(model, q, qd, qdd, -h)[0]
    return sum(
        b.mass * (cp - 2 * c0 + cm) / h**2
        for b, cp, c0, cm in zip(
            model.bodies,
            _centres_of_mass(model, plus),
            _centres_of_mass(model, q),
            _centres_of_mass(model, minus),
            strict=True,
        )
    )


def test_tree_identities_with_rolling() -> None:
    """M symmetric positive definite, ID(FD) = T, ground force = momentum rate - weight.

    The momentum rate from second time differences of the centres of mass along the
    exact motion (no use of the RNEA's accelerations).
    """
    model = _disc(PENDULUM_TREE)
    rng = np.random.default_rng(11)
    for _ in range(5):
        q, qd = _random_disc_state(rng, model.nq)
        qd = np.concatenate([qd, rng.normal(size=1)])
        tau = rng.normal(size=1)
        m = model.mass_matrix(q)
        assert_close(m, m.T, 1e-15, "M symmetric")
        assert np.linalg.eigvalsh(m).min() > 1e-6
        qdd = model.forward_dynamics(q, qd, tau)
        assert_close(model.inverse_dynamics(q, qd, qdd), model.joint_forces(q, qd, tau), 1e-12)
        momentum_rate = (
            4 * _momentum_rate(model, q, qd, qdd, 1e-3) - _momentum_rate(model, q, qd, qdd, 2e-3)
        ) / 3  # Richardson: O(h^4)
        force = momentum_rate - sum(b.mass for b in model.bodies) * model.gravity
        c, s = math.cos(q[0]), math.sin(q[0])
        rows = [c * force[0] + s * force[1], -s * force[0] + c * force[1], force[2]]
        assert_close(model.contact_forces(q, qd, tau)[:, 0], rows, 1e-7, "momentum")


def test_load_on_a_wheel_is_the_same_as_a_link() -> None:
    """A pendulum bob held as a load (free body, KKT) equals the same bob as a link."""
    tree = _disc(PENDULUM_TREE)
    chain = ClosedChainNumeric(parse_topology(PENDULUM_LOAD))
    assert chain.nq == tree.nq == 6  # 4 joints + 2 contact coordinates
    rng = np.random.default_rng(13)
    for _ in range(5):
        q, qd = _random_disc_state(rng, tree.nq)
        qd = np.concatenate([qd, rng.normal(size=1)])
        tau = rng.normal(size=1)
        qdd, _, _ = chain.forward_dynamics(q, qd, tau)
        assert_close(qdd, tree.forward_dynamics(q, qd, tau), 1e-11, "qdd")
        assert_close(
            chain.contact_forces(q, qd, tau), tree.contact_forces(q, qd, tau), 1e-11, "contact"
        )
        assert_close(sum(chain.energy(q, qd)), sum(tree.energy(q, qd)), 1e-13, "energy")


def test_disc_energy_conserved() -> None:
    """Undamped disc, 1 s of DOP853 (rtol = atol = 1e-12): measured |dE| = 3.6e-12 J."""
    model = _disc()
    nq = model.nq

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        q, qd = y[:nq], y[nq:]
        return np.concatenate([model.position_rates(q, qd), model.forward_dynamics(q, qd, [])])

    y0 = np.array([0.2, 0.3, 0.0, 0.1, -0.2, 0.5, -0.4, 8.0])
    sol = solve_ivp(
        rhs, (0, 1), y0, method="DOP853", rtol=1e-12, atol=1e-12, t_eval=np.linspace(0, 1, 51)
    )
    assert sol.success
    energies = np.array([model.energy(y[:nq], y[nq:]) for y in sol.y.T])
    assert np.ptp(energies[:, 0]) > 0.3  # the lean really oscillates
    assert np.abs(energies.sum(axis=1) - energies[0].sum()).max() < 1e-10
    assert np.ptp(sol.y[3]) > 1.0  # and the disc really rolls


# --------------------------------------------------------------------------- the cart


@functools.lru_cache(maxsize=1)
def _cart() -> ClosedChainNumeric:
    return ClosedChainNumeric(load_topology(CART))


def _random_cart_states(n: int, seed: int) -> list[tuple[np.ndarray, tuple[float, float]]]:
    rng = np.random.default_rng(seed)
    scale = np.array([2, 2, 3, 3, 3, 3, 2, 4, 4])
    return [(rng.uniform(-1, 1, 9) * scale, tuple(rng.normal(size=2))) for _ in range(n)]


def test_cart_layout() -> None:
    chain = _cart()
    topology = chain.topology
    assert chain.nv == len(topology.state_names) == 8
    assert chain.nq == len(topology.position_names) == 12
    assert topology.input_names == ("tau_hub_left", "tau_hub_right")
    assert chain.tree.n_wheels == 2


@pytest.mark.parametrize(("state", "tau"), _random_cart_states(20, 0))
def test_cart_matches_kane(state: np.ndarray, tau: tuple[float, float]) -> None:
    """Accelerations, normal and longitudinal forces, the lateral sum and energy (1e-9)."""
    chain = _cart()
    ref = kc.forward(CART_H, state, tau)
    q, qd = kc.model_coordinates(state)
    assert np.abs(chain.closure_residual(q)).max() < 1e-14
    assert np.abs(chain.velocity_constraint(q) @ qd).max() < 1e-14
    qdd, _, _ = chain.forward_dynamics(q, qd, tau)
    got = {
        "theta_dd": qdd[2] - qdd[3],
        "phi1_dd": qdd[2],
        "phi2_dd": qdd[6],
        "psi_dd": qdd[0],
    }
    for name, value in got.items():
        assert_close(value, ref[name], CART_RTOL, name)
    assert_close(qdd[4], ref["psi_dd"], CART_RTOL, "psi_dd (right wheel)")
    assert_close(qdd[[1, 5]], [0.0, 0.0], CART_RTOL, "camber_dd")
    assert_close(qdd[2] - qdd[3], qdd[6] - qdd[7], CART_RTOL, "one body pitch")
    qdd_w, _, _ = chain.forward_dynamics_welded(q, qd, tau)
    assert_close(qdd_w, qdd, CART_RTOL, "welded qdd")
    forces = chain.contact_forces(q, qd, tau)
    assert_close(forces[0], [ref["F1"], ref["F2"]], CART_RTOL, "longitudinal")
    assert_close(forces[2], [ref["N1"], ref["N2"]], CART_RTOL, "normal")
    assert_close(forces[1].sum(), ref["L_sum"], CART_RTOL, "lateral sum")
    assert_close(sum(chain.energy(q, qd)), kc.energy(CART_H, state), CART_RTOL, "energy")
    # contact rates: the axle midpoint's velocity moved to each contact
    psi, psi_d, d = state[2], ref["psi_d"], kc.D
    expected = [
        ref["x_d"] - d * math.cos(psi) * psi_d,
        ref["y_d"] - d * math.sin(psi) * psi_d,
        ref["x_d"] + d * math.cos(psi) * psi_d,
        ref["y_d"] + d * math.sin(psi) * psi_d,
    ]
    assert_close(chain.tree.contact_rates(q, qd), expected, CART_RTOL, "contact rates")


def test_cart_self_stress_is_the_lateral_difference() -> None:
    """One self-stress: equal and opposite lateral forces; nothing else indeterminate."""
    chain = _cart()
    for state, tau in _random_cart_states(3, 1):
        q, qd = kc.model_coordinates(state)
        stresses = chain.contact_force_self_stresses(q)
        assert stresses.shape == (1, 3, 2)
        mode = stresses[0]
        assert np.abs(mode[[0, 2]]).max() < 1e-12  # longitudinal and normal determinate
        assert abs(mode[1, 0]) > 0.1
        assert abs(mode[1, 0] + mode[1, 1]) < 1e-12  # the sum is determinate
        # the KKT lambda is minimum-norm: orthogonal to the self-stress
        _, _, wrenches = chain.forward_dynamics(q, qd, tau)
        assert abs(wrenches.reshape(-1) @ chain.self_stresses(q)[:, 0]) < 1e-9


def test_cart_at_rest_upright() -> None:
    """Each normal force is (8 + 2 x 2) 9.81 / 2 = 58.86 N; no friction, no motion."""
    chain = _cart()
    q, qd = kc.model_coordinates(np.array([0.4, -0.3, 0.7, 0.0, 0.2, -1.0, 0.0, 0.0, 0.0]))
    forces = chain.contact_forces(q, qd, (0.0, 0.0))
    assert_close(forces[2], [58.86, 58.86], 1e-12, "normal")
    assert_close(forces[:2], np.zeros((2, 2)), 1e-12, "tangential")
    assert_close(chain.forward_dynamics(q, qd, (0.0, 0.0))[0], np.zeros(8), 1e-12, "qdd")


def test_cart_closure_jacobian_and_projection() -> None:
    """The closure Jacobian over all 12 entries; Newton moves the contacts onto the closure."""
    chain = _cart()
    rng = np.random.default_rng(17)
    q0, qd0 = kc.model_coordinates(_random_cart_states(1, 2)[0][0])
    q = q0 + rng.normal(scale=0.05, size=chain.nq)
    h = 1e-6
    numeric = np.column_stack(
        [
            (chain.closure_residual(q + h * e) - chain.closure_residual(q - h * e)) / (2 * h)
            for e in np.eye(chain.nq)
        ]
    )
    jac = chain.closure_jacobian(q)
    assert jac.shape == (6, 12)
    assert_close(jac, numeric, 1e-7, "closure Jacobian")
    assert np.abs(jac[:, 8:]).max() > 0.1  # the contacts enter the closure
    q_c, qd_c = chain.project_consistent(q, qd0 + rng.normal(scale=0.1, size=chain.nv))
    assert np.abs(chain.closure_residual(q_c)).max() <= 1e-13
    assert np.abs(chain.velocity_constraint(q_c) @ qd_c).max() < 1e-12
    assert np.abs(q_c[8:] - q[8:]).max() > 1e-4  # the contacts moved
    assert abs(q_c[1]) < 1e-12 and abs(q_c[5]) < 1e-12  # both wheels upright on flat ground
    # velocity-level closure = position-level closure along q_dot = N qd
    a_mat = chain.velocity_constraint(q_c)
    _, s, vt = np.linalg.svd(a_mat)
    basis = vt[int(np.sum(s > 1e-10 * s[0])) :].T
    assert basis.shape[1] == 3  # two wheel spins and the body pitch
    rate_map = chain.tree.position_rate_map(q_c)
    assert np.abs(chain.closure_jacobian(q_c) @ rate_map @ basis).max() < 1e-12
    # the projected state still matches Kane (with the state read back from q_c, qd_c)
    psi = q_c[0]
    x = 0.5 * (q_c[8] + q_c[10])
    y = 0.5 * (q_c[9] + q_c[11])
    pitch, pitch_d = q_c[2] - q_c[3], qd_c[2] - qd_c[3]
    state = np.array([x, y, psi, pitch, q_c[2], q_c[6], pitch_d, qd_c[2], qd_c[6]])
    ref = kc.forward(CART_H, state, (0.3, -0.1))
    qdd, _, _ = chain.forward_dynamics(q_c, qd_c, (0.3, -0.1))
    assert_close(qdd[2] - qdd[3], ref["theta_dd"], 1e-9, "theta_dd after projection")


def test_cart_energy_conserved() -> None:
    """Scenario-B-like (pitch 0.3, turning), tau = 0: 1 s of DOP853 at 1e-12 on the KKT.

    Measured: |E - E0| <= 1.2e-10 J of 46.9 J (31 J exchanged), closure residual and
    velocity constraint drift ~1e-14 (no projection during the integration).
    """
    chain = _cart()
    nq = chain.nq
    q0, qd0 = kc.model_coordinates(np.array([0, 0, 0, 0.3, 0, 0, 0.5, 1.0, 3.0]))

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        q, qd = y[:nq], y[nq:]
        qdd = chain.forward_dynamics(q, qd, (0.0, 0.0))[0]
        return np.concatenate([chain.tree.position_rates(q, qd), qdd])

    sol = solve_ivp(
        rhs,
        (0.0, 1.0),
        np.concatenate([q0, qd0]),
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        t_eval=np.linspace(0.0, 1.0, 21),
    )
    assert sol.success
    energies = np.array([chain.energy(y[:nq], y[nq:]) for y in sol.y.T])
    assert np.ptp(energies[:, 0]) > 10.0
    assert np.abs(energies.sum(axis=1) - energies[0].sum()).max() < 2e-9
    for y in sol.y.T:
        assert np.abs(chain.closure_residual(y[:nq])).max() < 1e-11
        assert np.abs(chain.velocity_constraint(y[:nq]) @ y[nq:]).max() < 1e-11
    # the cart turned (psi_d = r (phi2_d - phi1_d) / 2d > 0) and drove off
    assert sol.y[0, -1] > 0.5 and np.hypot(sol.y[8, -1], sol.y[9, -1] - kc.D) > 0.1


def test_lengths_are_checked() -> None:
    model = _disc()
    with pytest.raises(ValueError, match="nq = 5"):
        model.forward_dynamics(np.zeros(3), np.zeros(3), [])
    with pytest.raises(ValueError, match="nv = 3"):
        model.forward_dynamics(np.zeros(5), np.zeros(5), [])
