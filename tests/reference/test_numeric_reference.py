"""soagen.reference.numeric against Pinocchio, physics and hand-derived examples."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from soagen.model.parse import load_topology, parse_topology
from soagen.model.topology import Topology
from soagen.reference.numeric import NumericModel
from soagen.reference.spatial_np import rot_axis, rpy_matrix
from tests.peers.pin_model import PinReference, build_pin_reference
from tests.random_topologies import random_state, random_topology_yaml

SEEDS = range(30)
EXAMPLES = [  # Pinocchio has no rolling contact: the cart is checked against Kane's method
    path
    for path in sorted((Path(__file__).resolve().parents[2] / "examples").glob("*.yaml"))
    if "rolling:" not in path.read_text(encoding="utf-8")
]
RTOL = 1e-9


def assert_close(actual: object, expected: object, rtol: float = RTOL, what: str = "") -> None:
    """``assert_allclose`` with an absolute floor scaled to the size of ``expected``."""
    expected = np.asarray(expected, dtype=float)
    scale = max(1.0, float(np.linalg.norm(expected)))
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale, err_msg=what)


def _models(seed: int) -> tuple[Topology, NumericModel, PinReference]:
    topology = parse_topology(random_topology_yaml(seed), f"<random {seed}>")
    return topology, NumericModel(topology), build_pin_reference(topology)


# --------------------------------------------------------------------------- vs Pinocchio


@pytest.mark.parametrize("seed", SEEDS)
def test_dynamics_match_pinocchio(seed: int) -> None:
    topology, num, ref = _models(seed)
    rng = np.random.default_rng(1000 + seed)
    for _ in range(2):
        q, qd, tau = random_state(topology, rng)
        assert_close(num.mass_matrix(q), ref.mass_matrix(q), what="M")
        assert_close(num.bias_forces(q, qd), ref.bias_forces(q, qd), what="C")
        assert_close(num.joint_forces(q, qd, tau), ref.joint_forces(q, qd, tau), what="T")
        assert_close(num.forward_dynamics(q, qd, tau), ref.forward_dynamics(q, qd, tau), what="qdd")
        assert_close(num.tip_jacobian(q), ref.tip_jacobian(q), what="J")


@pytest.mark.parametrize("seed", SEEDS)
def test_kinematics_energy_and_wrenches_match_pinocchio(seed: int) -> None:
    topology, num, ref = _models(seed)
    rng = np.random.default_rng(2000 + seed)
    q, qd, _ = random_state(topology, rng)
    for (r, p), (r_ref, p_ref) in zip(
        num.body_poses(q) + num.tip_poses(q),
        ref.frame_poses(q, ref.link_frames + ref.tip_frames),
        strict=True,
    ):
        assert_close(r, r_ref, what="rotation")
        assert_close(p, p_ref, what="position")
    assert_close(num.energy(q, qd), ref.energy(q, qd), what="energy")
    qdd = rng.normal(size=num.nv)
    wrenches = rng.normal(size=(len(topology.arms), 6))
    assert_close(
        num.inverse_dynamics(q, qd, qdd, wrenches),
        ref.inverse_dynamics(q, qd, qdd, wrenches),
        what="inverse dynamics with tip wrenches",
    )


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_examples_match_pinocchio(path: Path) -> None:
    topology = load_topology(path)
    params = {p.name: 1.3 * p.default for p in topology.parameters}
    num, ref = NumericModel(topology, params), build_pin_reference(topology, params)
    q, qd, tau = random_state(topology, np.random.default_rng(7))
    assert_close(num.mass_matrix(q), ref.mass_matrix(q))
    assert_close(num.forward_dynamics(q, qd, tau), ref.forward_dynamics(q, qd, tau))
    assert_close(num.tip_jacobian(q), ref.tip_jacobian(q))


def test_parameter_overrides_change_the_model() -> None:
    seed = next(s for s in SEEDS if "m_a" in random_topology_yaml(s))
    topology = parse_topology(random_topology_yaml(seed))
    params = {"m_a": 2.5, "g": 3.0, "l_a": 0.7}
    num, ref = NumericModel(topology, params), build_pin_reference(topology, params)
    q, qd, _ = random_state(topology, np.random.default_rng(3))
    assert_close(num.mass_matrix(q), ref.mass_matrix(q))
    assert_close(num.bias_forces(q, qd), ref.bias_forces(q, qd))
    assert not np.allclose(num.bias_forces(q, qd), NumericModel(topology).bias_forces(q, qd))
    with pytest.raises(KeyError):
        NumericModel(topology, {"no_such_parameter": 1.0})


# --------------------------------------------------------------------------- physics identities


def _rk4(num: NumericModel, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, h: float):
    def f(x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[num.nv :], num.forward_dynamics(x[: num.nv], x[num.nv :], tau)])

    x = np.concatenate([q, qd])
    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x[: num.nv], x[num.nv :]


@pytest.mark.parametrize("seed", SEEDS)
def test_physics_identities(seed: int) -> None:
    topology, num, _ = _models(seed)
    q, qd, tau = random_state(topology, np.random.default_rng(3000 + seed))
    m = num.mass_matrix(q)
    np.testing.assert_array_equal(m, m.T)
    assert np.linalg.eigvalsh(m).min() > 0
    kinetic, _ = num.energy(q, qd)
    assert_close(kinetic, 0.5 * qd @ m @ qd, what="kinetic energy")
    qdd = num.forward_dynamics(q, qd, tau)
    assert_close(num.inverse_dynamics(q, qd, qdd), num.joint_forces(q, qd, tau), what="ID(FD)")
    wrenches = np.random.default_rng(seed).normal(size=(len(topology.arms), 6))
    jac = num.tip_jacobian(q)
    expected = m @ qdd + num.bias_forces(q, qd) + jac.T @ wrenches.reshape(-1)
    assert_close(num.inverse_dynamics(q, qd, qdd, wrenches), expected, what="J^T F")
    assert_close(num.tip_velocities(q, qd).reshape(-1), jac @ qd, what="tip velocity")


@pytest.mark.parametrize("seed", SEEDS)
def test_power_balance(seed: int) -> None:
    """dE/dt = qd . (S_u tau - D qd) along the motion.

    E is differentiated with the five-point stencil over single RK4 steps of +-h, +-2h
    (truncation error O(h^4); accelerations of light distal links reach 1e3 rad/s^2).
    """
    topology, num, _ = _models(seed)
    q, qd, tau = random_state(topology, np.random.default_rng(4000 + seed))
    h = 3e-5
    e = {s: sum(num.energy(*_rk4(num, q, qd, tau, s * h))) for s in (2, 1, -1, -2)}
    rate = (-e[2] + 8 * e[1] - 8 * e[-1] + e[-2]) / (12 * h)
    inputs = num.joint_forces(q, qd, tau) + num.stiffness * (q - num.rest)  # S_u tau - D qd
    power = float(qd @ inputs)
    assert_close(rate, power, rtol=1e-7)


@pytest.mark.parametrize("seed", SEEDS)
def test_gravity_and_springs_are_the_potential_gradient(seed: int) -> None:
    topology, num, _ = _models(seed)
    q, _, _ = random_state(topology, np.random.default_rng(5000 + seed))
    zero = np.zeros(num.nv)
    static = num.bias_forces(q, zero) - num.joint_forces(q, zero, np.zeros(len(num.actuated)))
    h = 1e-6
    grad = [
        (num.energy(q + h * e, zero)[1] - num.energy(q - h * e, zero)[1]) / (2 * h)
        for e in np.eye(num.nv)
    ]
    assert_close(static, grad, rtol=1e-6)


@pytest.mark.parametrize("seed", SEEDS[:10])
def test_tip_jacobian_is_the_pose_derivative(seed: int) -> None:
    topology, num, _ = _models(seed)
    q, qd, _ = random_state(topology, np.random.default_rng(6000 + seed))
    h = 1e-6
    after, before = num.tip_poses(q + h * qd), num.tip_poses(q - h * qd)
    poses = num.tip_poses(q)
    for a, twist in enumerate(num.tip_velocities(q, qd)):
        r_dot = (after[a][0] - before[a][0]) / (2 * h)
        omega_hat = r_dot @ poses[a][0].T
        omega = np.array([omega_hat[2, 1], omega_hat[0, 2], omega_hat[1, 0]])
        assert_close(twist[:3], omega, rtol=1e-6)
        assert_close(twist[3:], (after[a][1] - before[a][1]) / (2 * h), rtol=1e-6)


# --------------------------------------------------------------------------- hand-built examples

PENDULUM = """
name: pendulum
gravity: [0, 0, -g]
parameters: {g: 9.81, m: 1.7, l: 0.6, i: 0.04}
arms:
  - name: arm
    base: {position: [0.1, 0.2, 0.3]}
    links:
      - name: rod
        joint: {type: revolute, axis: [0, 1, 0], actuated: true, stiffness: 3.0, rest: 0.2,
                damping: 0.5}
        mass: m
        com: [0, 0, -l]
        inertia: {ixx: 0.03, iyy: i, izz: 0.02}
    tip: {position: [0, 0, -2*l]}
"""


def test_single_pendulum_by_hand() -> None:
    num = NumericModel(parse_topology(PENDULUM))
    m, ln, i, g = 1.7, 0.6, 0.04, 9.81
    q, qd, tau = np.array([0.7]), np.array([-1.3]), np.array([0.9])
    assert_close(num.mass_matrix(q), [[i + m * ln**2]])
    assert_close(num.bias_forces(q, qd), [m * g * ln * math.sin(0.7)])
    assert_close(num.joint_forces(q, qd, tau), [0.9 - 3.0 * (0.7 - 0.2) - 0.5 * -1.3])
    # rotation about +y carries the rod (0, 0, -ln) to (-ln sin q, 0, -ln cos q)
    [(rot, p)] = num.tip_poses(q)
    assert_close(p, [0.1 - 2 * ln * math.sin(0.7), 0.2, 0.3 - 2 * ln * math.cos(0.7)])
    assert_close(rot, rot_axis(np.array([0.0, 1.0, 0.0]), 0.7))
    twist = num.tip_velocities(q, qd)[0]
    assert_close(
        twist, [0, -1.3, 0, -2 * ln * math.cos(0.7) * -1.3, 0, 2 * ln * math.sin(0.7) * -1.3]
    )
    kinetic, potential = num.energy(q, qd)
    assert_close(kinetic, 0.5 * (i + m * ln**2) * 1.3**2)
    assert_close(potential, m * g * (0.3 - ln * math.cos(0.7)) + 1.5 * 0.5**2)


FRAMES = """
name: frames
arms:
  - name: arm
    base: {position: [1, 2, 3], rpy: [0.1, 0.2, 0.3]}
    links:
      - name: ball
        joint: {type: spherical, sequence: zxy}
        offset: [0.5, 0, 0]
        rpy: [0, 0, 1.5707963267948966]
        mass: 1
        inertia: {ixx: 0.1, iyy: 0.1, izz: 0.1}
      - name: weld
        joint: {type: fixed}
        offset: [0, 0.2, 0]
        rpy: [0.4, 0, 0]
        mass: 0.5
      - name: slider
        joint: {type: prismatic, axis: [0, 0, 2]}
        mass: 1
    tip: {position: [0, 0, 0.1], rpy: [0, 0.5, 0]}
"""


def test_frame_conventions_by_hand() -> None:
    num = NumericModel(parse_topology(FRAMES))
    q = np.array([0.3, -0.4, 0.5, 0.25])
    ex, ey, ez = np.eye(3)
    r_base = rot_axis(ez, 0.3) @ rot_axis(ey, 0.2) @ rot_axis(ex, 0.1)
    assert_close(rpy_matrix(0.1, 0.2, 0.3), r_base)
    r_joint = r_base @ rot_axis(ez, math.pi / 2)
    p_ball = np.array([1.0, 2.0, 3.0]) + r_base @ [0.5, 0, 0]
    r_ball = r_joint @ rot_axis(ez, 0.3) @ rot_axis(ex, -0.4) @ rot_axis(ey, 0.5)
    r_weld, p_weld = r_ball @ rot_axis(ex, 0.4), p_ball + r_ball @ [0, 0.2, 0]
    p_slider = p_weld + r_weld @ ez * 0.25  # the axis is normalized
    poses = num.body_poses(q)
    for (r, p), (r_ref, p_ref) in zip(
        poses, [(r_ball, p_ball), (r_weld, p_weld), (r_weld, p_slider)], strict=True
    ):
        assert_close(r, r_ref)
        assert_close(p, p_ref)
    [(r_tip, p_tip)] = num.tip_poses(q)
    assert_close(r_tip, r_weld @ rot_axis(ey, 0.5))
    assert_close(p_tip, p_slider + r_weld @ [0, 0, 0.1])
    assert num.nv == 4 and num.mass_matrix(q).shape == (4, 4)
