"""Force elements (springs, dampers, constant and input forces) in soagen.reference.numeric.

Checked against a pendulum derived by hand, against the energy balance
dE/dt = input power + force power - dissipation at random states of random topologies
(springs, dampers, constant world- and body-frame forces, input forces, points on links,
loads and the world), and against finite differences of the element springs' potential
and of the ends' distance (Rayleigh dissipation). The geometry of the test (points,
velocities, forces) is computed here from the public link and tip poses, not from the
model's force code.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
import yaml

from soagen.model.expressions import evaluate_float
from soagen.model.parse import parse_topology
from soagen.model.topology import Attachment, Topology
from soagen.reference.numeric import NumericModel
from soagen.reference.spatial_np import rpy_matrix
from tests.random_topologies import random_state, random_topology_dict

SEEDS = range(12)


def assert_close(actual: object, expected: object, rtol: float, what: str = "") -> None:
    """``assert_allclose`` with an absolute floor scaled to the size of ``expected``."""
    expected = np.asarray(expected, dtype=float)
    scale = max(1.0, float(np.linalg.norm(expected)))
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale, err_msg=what)


# --------------------------------------------------------------------------- a pendulum by hand

L_ROD = 0.5  # bob in the link frame at (0, 0, -L_ROD); the joint turns about y
ANCHOR = (0.3, 0.0, 0.1)  # world end of the spring


def _pendulum(forces: str, actuated: bool = False) -> Topology:
    text = f"""
name: pendulum
parameters:
  k: 40.0
  k3: 300.0
  l0: 0.2
  c: 0.7
arms:
  - name: arm
    links:
      - name: rod
        joint: {{type: revolute, axis: [0, 1, 0], actuated: {str(actuated).lower()}}}
        mass: 1.5
        com: [0, 0, -{L_ROD}]
forces:
{forces}
"""
    return parse_topology(text, "<pendulum>")


def _bob(q: float) -> np.ndarray:
    return np.array([-L_ROD * math.sin(q), 0.0, -L_ROD * math.cos(q)])


def _hand_length(q: float) -> tuple[float, float]:
    """|p_bob - anchor| and its derivative (the spring's moment arm about the pivot)."""
    ax, _, az = ANCHOR
    s, c = math.sin(q), math.cos(q)
    length = math.hypot(L_ROD * s + ax, L_ROD * c + az)
    return length, L_ROD * (ax * c - az * s) / length


SPRING = f"""
  - name: spring
    type: spring
    from: {{point: {list(ANCHOR)}}}
    to: {{body: rod, point: [0, 0, -{L_ROD}]}}
    stiffness: k
    free_length: l0
"""


@pytest.mark.parametrize("q", [-2.5, -0.7, 0.0, 0.4, 1.3, 3.0])
def test_pendulum_linear_spring_by_hand(q: float) -> None:
    """T = -k d dL/dq with dL/dq = l (a_x cos q - a_z sin q) / L; V = k d^2 / 2."""
    model = NumericModel(_pendulum(SPRING))
    k, l0 = 40.0, 0.2
    length, arm = _hand_length(q)
    d = length - l0
    T = model.joint_forces([q], [0.0], [])
    assert_close(T, [-k * d * arm], 1e-13, "joint torque")
    assert_close(model.element_forces([q], [0.0], []), [-k * d * arm], 1e-13)
    _, potential = model.energy([q], [0.0])
    gravity = 1.5 * 9.81 * _bob(q)[2]
    assert_close(potential, gravity + 0.5 * k * d**2, 1e-13, "potential")
    # the force on the bob pulls it towards the anchor (tension k d > 0 when stretched)
    ((_, points, forces),) = model.element_point_forces([q], [0.0], [])
    assert_close(points, [ANCHOR, _bob(q)], 1e-14)
    u = (_bob(q) - np.array(ANCHOR)) / length
    assert_close(forces, [k * d * u, -k * d * u], 1e-13)


@pytest.mark.parametrize("q, qd", [(-1.1, 0.8), (0.3, -2.0), (2.2, 0.5)])
def test_pendulum_spring_damper_cubic_by_hand(q: float, qd: float) -> None:
    """T = -(k d + k3 d^3 + c L') dL/dq with L' = dL/dq qd; V = k d^2/2 + k3 d^4/4."""
    model = NumericModel(
        _pendulum(
            SPRING.replace("type: spring", "type: spring_damper")
            + "    cubic_stiffness: k3\n    damping: c\n"
        )
    )
    k, k3, l0, c = 40.0, 300.0, 0.2, 0.7
    length, arm = _hand_length(q)
    d = length - l0
    tension = k * d + k3 * d**3 + c * arm * qd
    assert_close(model.joint_forces([q], [qd], []), [-tension * arm], 1e-13)
    _, potential = model.energy([q], [qd])
    expected = 1.5 * 9.81 * _bob(q)[2] + 0.5 * k * d**2 + 0.25 * k3 * d**4
    assert_close(potential, expected, 1e-13)


@pytest.mark.parametrize("q", [-2.0, 0.0, 0.9])
def test_pendulum_point_forces_by_hand(q: float) -> None:
    """A force F along x at the bob: world axes -F l cos q, body axes -F l, input likewise."""
    forces = """
  - {name: fw, type: force, at: {body: rod, point: [0, 0, -0.5]}, direction: [2, 0, 0],
     frame: world, magnitude: 3.0}
  - {name: fb, type: force, at: {body: rod, point: [0, 0, -0.5]}, direction: [1, 0, 0],
     magnitude: 5.0}
  - {name: fu, type: force, at: {body: rod, point: [0, 0, -0.5]}, direction: [0, 0, -1],
     frame: world, input: true}
"""
    topology = _pendulum(forces, actuated=True)
    assert topology.input_names == ("tau_rod", "u_fu")
    model = NumericModel(topology)
    tau_joint, u = 0.25, 7.0
    s, c = math.sin(q), math.cos(q)
    # dp_bob/dq = (-l cos q, 0, l sin q); fu pushes down: -u l sin q
    expected = tau_joint - 3.0 * L_ROD * c - 5.0 * L_ROD - u * L_ROD * s
    assert_close(model.joint_forces([q], [0.4], [tau_joint, u]), [expected], 1e-13)
    assert model.element_potential([q]) == 0.0  # point forces store no energy
    with pytest.raises(ValueError, match="tau_rod, u_fu"):
        model.joint_forces([q], [0.0], [tau_joint])


def test_without_forces_behaviour_is_unchanged() -> None:
    data = random_topology_dict(3)
    data.pop("forces", None)
    topology = parse_topology(yaml.safe_dump(data, sort_keys=False), "<no forces>")
    model = NumericModel(topology)
    q, qd, tau = random_state(topology, np.random.default_rng(0))
    assert model.input_names == tuple(f"tau_{topology.dof_names[i]}" for i in model.actuated)
    expected = -model.stiffness * (q - model.rest) - model.damping * qd
    expected[list(model.actuated)] += tau
    np.testing.assert_array_equal(model.joint_forces(q, qd, tau), expected)
    assert model.element_potential(q) == 0.0
    assert model.element_point_forces(q, qd, tau) == []


# --------------------------------------------------------------------------- random topologies


def _box_inertia() -> dict[str, float]:
    return {"ixx": 0.004, "iyy": 0.005, "izz": 0.006}


def _with_forces(seed: int, kinds: tuple[str, ...] | None = None) -> Topology:
    """A random topology with loads (first grasp on a random arm) and random force elements.

    The stiffness of every spring-type element is the parameter ``ks`` (an expression).
    """
    rng = np.random.default_rng(10_000 + seed)
    data = random_topology_dict(seed)
    data.setdefault("parameters", {})["ks"] = {"value": 35.0, "unit": "N/m"}
    arms = [arm["name"] for arm in data["arms"]]
    order = [arms[i] for i in rng.permutation(len(arms))]

    def placement() -> dict[str, list[float]]:
        return {
            "position": [float(v) for v in rng.uniform(-0.2, 0.2, 3)],
            "rpy": [float(v) for v in rng.uniform(-math.pi, math.pi, 3)],
        }

    loads: list[dict[str, Any]] = []
    if len(order) >= 2 and rng.random() < 0.5:  # a closed chain: two grasps
        loads.append(
            {
                "name": "box",
                "mass": 0.4,
                "inertia": _box_inertia(),
                "grasps": [{"arm": order[0], **placement()}, {"arm": order[1], **placement()}],
            }
        )
        order = order[2:]
    if order:
        loads.append(
            {
                "name": "tool",
                "mass": 0.3,
                "com": [0.0, 0.05, 0.0],
                "inertia": _box_inertia(),
                "grasps": [{"arm": order[0], **placement()}],
            }
        )
    if loads:
        data["loads"] = loads
    links = [link["name"] for arm in data["arms"] for link in arm["links"]]
    bodies = ["", *links, *(load["name"] for load in loads)]

    def end(on_body: bool = False) -> dict[str, Any]:
        choices = bodies[1:] if on_body else bodies
        out: dict[str, Any] = {"point": [float(v) for v in rng.uniform(-0.3, 0.3, 3)]}
        body = str(choices[int(rng.integers(len(choices)))])
        if body:
            out["body"] = body
        return out

    def two_ends() -> dict[str, Any]:
        a = end()
        return {"from": a, "to": end(on_body="body" not in a)}

    forces: list[dict[str, Any]] = []
    for i in range(6):
        forces.append(
            {
                "name": f"s{i}",
                "type": "spring",
                **two_ends(),
                "stiffness": "ks",
                "cubic_stiffness": float(rng.uniform(0, 80)),
                "free_length": float(rng.uniform(0, 0.5)),
            }
        )
        forces.append(
            {"name": f"d{i}", "type": "damper", **two_ends(), "damping": float(rng.uniform(0.1, 3))}
        )
        forces.append(
            {
                "name": f"sd{i}",
                "type": "spring_damper",
                **two_ends(),
                "stiffness": float(rng.uniform(1, 60)),
                "free_length": 0.3,
                "damping": float(rng.uniform(0.1, 2)),
            }
        )
        frame = "world" if i % 2 else "body"
        forces.append(
            {
                "name": f"f{i}",
                "type": "force",
                "at": end(),
                "frame": frame,
                "direction": [float(v) for v in rng.normal(size=3)],
                "magnitude": float(rng.uniform(-4, 4)),
            }
        )
        forces.append(
            {
                "name": f"u{i}",
                "type": "force",
                "at": end(),
                "frame": frame,
                "direction": [float(v) for v in rng.normal(size=3)],
                "input": True,
            }
        )
    if kinds is not None:
        forces = [f for f in forces if f["type"] in kinds]
    data["forces"] = forces
    return parse_topology(yaml.safe_dump(data, sort_keys=False), f"<forces {seed}>")


def _floats(values: Any) -> np.ndarray:
    return np.array([evaluate_float(v, {}) for v in values])


class _Geometry:
    """Points, frames and velocities of attachments from the public poses of a model."""

    def __init__(self, topology: Topology, model: NumericModel) -> None:
        self.topology, self.model = topology, model
        self.links = [link.name for arm in topology.arms for link in arm.links]
        self.env = model.params

    def frame(self, body: str, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World rotation and origin of a link frame, a load frame L or the world."""
        if not body:
            return np.eye(3), np.zeros(3)
        if body in self.links:
            return self.model.body_poses(q)[self.links.index(body)]
        load = next(ld for ld in self.topology.loads if ld.name == body)
        grasp = load.grasps[0]
        arm = [a.name for a in self.topology.arms].index(grasp.arm)
        r_wt, p_wt = self.model.tip_poses(q)[arm]
        r_lt = rpy_matrix(*(evaluate_float(v, self.env) for v in grasp.rpy))
        p_lt = np.array([evaluate_float(v, self.env) for v in grasp.position])
        r_wl = r_wt @ r_lt.T
        return r_wl, p_wt - r_wl @ p_lt

    def point(self, end: Attachment, q: np.ndarray) -> np.ndarray:
        r, p = self.frame(end.body, q)
        return p + r @ np.array([evaluate_float(v, self.env) for v in end.point])

    def velocity(
        self, end: Attachment, q: np.ndarray, qd: np.ndarray, h: float = 1e-6
    ) -> np.ndarray:
        """Central difference of the point's position along qd (error ~ h^2)."""
        return (self.point(end, q + h * qd) - self.point(end, q - h * qd)) / (2 * h)

    def length(self, element: Any, q: np.ndarray) -> float:
        return float(
            np.linalg.norm(self.point(element.ends[1], q) - self.point(element.ends[0], q))
        )

    def potential(self, q: np.ndarray) -> float:
        """Element springs: k d^2/2 + k3 d^4/4."""
        out = 0.0
        for e in self.topology.forces:
            if e.kind != "force":
                d = self.length(e, q) - evaluate_float(e.free_length, self.env)
                k, k3 = (evaluate_float(v, self.env) for v in (e.stiffness, e.cubic_stiffness))
                out += 0.5 * k * d**2 + 0.25 * k3 * d**4
        return out

    def force_power(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> float:
        """Power of the point forces: sum f . v (world- and body-frame, constant and input)."""
        inputs = dict(zip(self.topology.input_names, tau, strict=True))
        out = 0.0
        for e in self.topology.forces:
            if e.kind != "force":
                continue
            direction = np.array([evaluate_float(v, self.env) for v in e.direction])
            direction /= np.linalg.norm(direction)
            if e.frame == "body":
                direction = self.frame(e.ends[0].body, q)[0] @ direction
            size = inputs[f"u_{e.name}"] if e.is_input else evaluate_float(e.magnitude, self.env)
            out += size * float(direction @ self.velocity(e.ends[0], q, qd))
        return out

    def dissipation(self, q: np.ndarray, qd: np.ndarray) -> float:
        """Element dampers c L'^2 plus joint dampers qd . D qd."""
        h = 1e-6
        out = 0.0
        for e in self.topology.forces:
            if e.kind != "force":
                rate = (self.length(e, q + h * qd) - self.length(e, q - h * qd)) / (2 * h)
                out += evaluate_float(e.damping, self.env) * rate**2
        joint_damping = np.concatenate(
            [[evaluate_float(v, self.env) for v in j.damping] for j in self.topology.joints]
        )
        return out + float(qd @ (joint_damping * qd))


@pytest.mark.parametrize("seed", SEEDS)
def test_points_and_forces_follow_the_attachments(seed: int) -> None:
    """The model's element ends sit where the link / load frames put them."""
    topology = _with_forces(seed)
    model = NumericModel(topology)
    geo = _Geometry(topology, model)
    rng = np.random.default_rng(seed)
    q, qd, _ = random_state(topology, rng)
    tau = rng.normal(0.0, 2.0, len(topology.input_names))
    got = model.element_point_forces(q, qd, tau)
    assert [name for name, _, _ in got] == [e.name for e in topology.forces]
    for e, (_, points, forces) in zip(topology.forces, got, strict=True):
        assert_close(points, [geo.point(end, q) for end in e.ends], 1e-13, e.name)
        if e.kind != "force":
            np.testing.assert_allclose(forces[0], -forces[1], atol=1e-14)
            assert abs(np.cross(forces[0], points[1] - points[0])).max() < 1e-12


@pytest.mark.parametrize("seed", SEEDS)
def test_energy_balance(seed: int) -> None:
    """dE/dt = qd.(S_u tau_joint) + sum f.v (point forces) - sum c L'^2 - qd.D qd.

    E = kinetic + gravity + joint springs + element springs (a constant world-frame force
    is conservative, but its potential is not in E: its power is counted on the right, as
    that of body-frame and input forces). dE/dt is the 5-point difference of E along the
    line (q + s qd, qd + s qdd), qdd from forward_dynamics; the right side uses point
    velocities and dL/dt by central differences of positions computed in this file.
    Seen over 40 seeds: relative error <= 2e-9 (of the largest power term, >= 1 W).
    """
    topology = _with_forces(seed)
    model = NumericModel(topology)
    geo = _Geometry(topology, model)
    rng = np.random.default_rng(500 + seed)
    h = 1e-4
    n_act = len(topology.actuated_dofs)
    for _ in range(3):
        q, qd, _ = random_state(topology, rng)
        tau = rng.normal(0.0, 2.0, len(topology.input_names))
        qdd = model.forward_dynamics(q, qd, tau)

        e = [sum(model.energy(q + s * qd, qd + s * qdd)) for s in (-2 * h, -h, h, 2 * h)]
        rate = (e[0] - 8 * e[1] + 8 * e[2] - e[3]) / (12 * h)
        joint_power = float(qd[list(topology.actuated_dofs)] @ tau[:n_act])
        force_power, dissipation = geo.force_power(q, qd, tau), geo.dissipation(q, qd)
        power = joint_power + force_power - dissipation
        scale = max(1.0, abs(joint_power), abs(force_power), dissipation)
        assert abs(rate - power) <= 1e-7 * scale, (rate, power)


@pytest.mark.parametrize("seed", SEEDS)
def test_spring_forces_are_minus_the_potential_gradient(seed: int) -> None:
    """With springs only: T(q, 0, 0) - C(q, 0) = -dV/dq, V the model's potential energy.

    Also: the model's element potential equals the one computed here. Seen: <= ~1e-9.
    """
    topology = _with_forces(seed, kinds=("spring", "spring_damper"))
    model = NumericModel(topology)
    geo = _Geometry(topology, model)
    rng = np.random.default_rng(900 + seed)
    q, _, _ = random_state(topology, rng)
    zero, tau = np.zeros(model.nv), np.zeros(len(topology.input_names))
    assert_close(model.element_potential(q), geo.potential(q), 1e-12, "element potential")
    h = 1e-6
    grad = np.zeros(model.nv)
    grad_elements = np.zeros(model.nv)
    for i in range(model.nv):
        e = np.zeros(model.nv)
        e[i] = h
        grad[i] = (model.energy(q + e, zero)[1] - model.energy(q - e, zero)[1]) / (2 * h)
        grad_elements[i] = (geo.potential(q + e) - geo.potential(q - e)) / (2 * h)
    generalized = model.joint_forces(q, zero, tau) - model.bias_forces(q, zero)
    assert_close(generalized, -grad, 1e-7, "T - C vs -dV/dq")
    assert_close(model.element_forces(q, zero, tau), -grad_elements, 1e-7, "element forces")


@pytest.mark.parametrize("seed", SEEDS)
def test_damper_forces_are_minus_the_rayleigh_gradient(seed: int) -> None:
    """Dampers only: Q = -dR/dqd with R = sum c (dL/dq . qd)^2 / 2, dL/dq by differences."""
    topology = _with_forces(seed, kinds=("damper",))
    model = NumericModel(topology)
    geo = _Geometry(topology, model)
    rng = np.random.default_rng(1300 + seed)
    q, qd, _ = random_state(topology, rng)
    tau = np.zeros(len(topology.input_names))
    h = 1e-6
    expected = np.zeros(model.nv)
    for e in topology.forces:
        grad = np.array(
            [
                (
                    geo.length(e, q + h * np.eye(model.nv)[i])
                    - geo.length(e, q - h * np.eye(model.nv)[i])
                )
                / (2 * h)
                for i in range(model.nv)
            ]
        )
        expected -= evaluate_float(e.damping, model.params) * float(grad @ qd) * grad
    assert_close(model.element_forces(q, qd, tau), expected, 1e-7, "damper forces")
    assert_close(model.element_forces(q, np.zeros(model.nv), tau), np.zeros(model.nv), 1e-15)


def test_load_point_equals_the_same_point_on_the_carrying_link() -> None:
    """A force element on a load acts as one on the first grasp's arm tip link."""
    text = """
name: carried
arms:
  - name: a
    links:
      - {name: l1, joint: {type: revolute, axis: [0, 0, 1]}, mass: 1, com: [0.1, 0, 0],
         inertia: {ixx: 0.01, iyy: 0.01, izz: 0.01}}
      - {name: l2, joint: {type: spherical, sequence: zyx}, offset: [0.3, 0, 0.1], mass: 1,
         com: [0.1, 0.02, 0], inertia: {ixx: 0.01, iyy: 0.02, izz: 0.02}}
    tip: {position: [0.2, 0.05, -0.1], rpy: [0.3, -0.4, 1.1]}
  - name: b
    base: {position: [0, 0.6, 0]}
    links:
      - {name: m1, joint: {type: revolute, axis: [1, 0, 0]}, mass: 1, com: [0, 0.1, 0],
         inertia: {ixx: 0.01, iyy: 0.01, izz: 0.01}}
loads:
  - name: box
    mass: 0.5
    inertia: {ixx: 0.01, iyy: 0.01, izz: 0.01}
    grasps:
      - {arm: a, position: [0.05, -0.1, 0.2], rpy: [-0.7, 0.2, 2.0]}
      - {arm: b}
forces:
  - {name: s, type: spring_damper, from: {point: [0.1, 0.2, 0.3]},
     to: {body: BODY, point: POINT}, stiffness: 30, free_length: 0.1, damping: 0.8}
  - {name: f, type: force, at: {body: BODY, point: POINT}, direction: DIRECTION,
     magnitude: 2.5}
"""
    p_l, dir_l = np.array([0.15, -0.05, 0.25]), np.array([0.3, -1.0, 0.5])
    r_nt, p_nt = rpy_matrix(0.3, -0.4, 1.1), np.array([0.2, 0.05, -0.1])
    r_lt, p_lt = rpy_matrix(-0.7, 0.2, 2.0), np.array([0.05, -0.1, 0.2])
    r_nl = r_nt @ r_lt.T
    p_n, dir_n = p_nt - r_nl @ p_lt + r_nl @ p_l, r_nl @ dir_l

    def model(body: str, point: np.ndarray, direction: np.ndarray) -> NumericModel:
        filled = (
            text.replace("BODY", body)
            .replace("POINT", str(point.tolist()))
            .replace("DIRECTION", str(direction.tolist()))
        )
        return NumericModel(parse_topology(filled, "<carried>"))

    on_load, on_link = model("box", p_l, dir_l), model("l2", p_n, dir_n)
    rng = np.random.default_rng(7)
    for _ in range(5):
        q, qd = rng.uniform(-1.0, 1.0, on_load.nv), rng.normal(size=on_load.nv)
        assert_close(on_load.joint_forces(q, qd, []), on_link.joint_forces(q, qd, []), 1e-13)
        assert_close(on_load.energy(q, qd), on_link.energy(q, qd), 1e-13)
