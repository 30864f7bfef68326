"""Force elements (springs, dampers, point forces) in generated models.

Power balance along the generated motion: dE/dt (CasADi gradient of the generated energy
times the generated xdot) equals the power of the inputs and of the non-conservative
forces minus the damper dissipation c (dL/dt)^2, with the spring length L(q) computed
here from the generated link poses (not from forces.py). Against the numeric reference:
joint forces of every element to 1e-12.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import yaml

from soagen.codegen.build import build_model
from soagen.model.parse import parse_topology
from soagen.reference.numeric import NumericModel
from tests.test_closed_chains import consistent_states

DATA = Path(__file__).parents[1] / "data" / "sprung_five_bar.yaml"


def load(drop: tuple[str, ...] = ()):  # type: ignore[no-untyped-def]
    data = yaml.safe_load(DATA.read_text())
    data["forces"] = [f for f in data["forces"] if f["name"] not in drop]
    topology = parse_topology(yaml.safe_dump(data), "sprung_five_bar.yaml")
    return topology, build_model(topology)


def energy_rate(topology, F):  # type: ignore[no-untyped-def]
    n, m = len(topology.state_dofs), len(topology.input_names)
    x, u = ca.SX.sym("x", 2 * n), ca.SX.sym("u", m)
    kin, pot = F["energy"](x[:n], x[n:], [])
    return ca.Function("rate", [x, u], [ca.jacobian(kin + pot, x) @ F["ode"](x, u, [])])


def test_springs_alone_conserve_energy() -> None:
    topology, built = parse_and_undamp()
    rate = energy_rate(topology, built.functions)
    for q, qd, tau in consistent_states(topology, seed=4, n=4):
        zero = np.zeros_like(tau)
        assert abs(float(rate(np.concatenate([q, qd]), zero))) < 1e-10


def parse_and_undamp():  # type: ignore[no-untyped-def]
    data = yaml.safe_load(DATA.read_text())
    data["forces"] = [f for f in data["forces"] if f["type"] != "force"]
    for f in data["forces"]:
        f.pop("damping", None)
        if f["type"] == "spring_damper":
            f["type"] = "spring"
    topology = parse_topology(yaml.safe_dump(data), "undamped.yaml")
    return topology, build_model(topology)


def knee_length(F, n: int) -> ca.Function:  # type: ignore[no-untyped-def]
    """|p_B - p_A| of the knee spring from the generated link poses (links 0 and 3)."""
    q = ca.SX.sym("q", n)
    p_links, R_links = F["kinematics"](q, ca.DM.zeros(n), [])[:2]
    a = p_links[:, 0] + R_links[:, 0:3] @ ca.DM([0.15, 0, 0])
    b = p_links[:, 3] + R_links[:, 9:12] @ ca.DM([0.1, 0, 0])
    length = ca.norm_2(b - a)
    return ca.Function("L", [q], [length, ca.jacobian(length, q)])


def test_damper_dissipates_c_times_length_rate_squared() -> None:
    topology, built = load(drop=("push", "wind"))
    F, n = built.functions, len(topology.state_dofs)
    rate, L = energy_rate(topology, F), knee_length(F, n)
    for q, qd, tau in consistent_states(topology, seed=5, n=4):
        zero = np.zeros_like(tau)
        L_dot = float(L(q)[1] @ qd)
        assert abs(float(rate(np.concatenate([q, qd]), zero)) + 0.5 * L_dot**2) < 1e-10


def test_input_and_joint_torques_add_their_power() -> None:
    topology, built = load(drop=("wind",))
    F, n = built.functions, len(topology.state_dofs)
    rate, L = energy_rate(topology, F), knee_length(F, n)
    q_s = ca.SX.sym("q", n)
    p_links, R_links = F["kinematics"](q_s, ca.DM.zeros(n), [])[:2]
    push_point = p_links[:, 1] + R_links[:, 3:6] @ ca.DM([0.2, 0, 0])
    push = ca.Function("push", [q_s], [ca.jacobian(push_point, q_s), R_links[:, 3:6]])
    actuated = [topology.state_dofs.index(k) for k in topology.actuated_dofs]
    for q, qd, tau in consistent_states(topology, seed=6, n=4):
        Jp, R = (m.full() for m in push(q))
        power = qd[actuated] @ tau[:2] + tau[2] * (R @ [0, 1, 0]) @ (Jp @ qd)
        L_dot = float(L(q)[1] @ qd)
        expected = power - 0.5 * L_dot**2
        assert abs(float(rate(np.concatenate([q, qd]), tau)) - expected) < 1e-9


def test_element_joint_forces_match_the_numeric_reference() -> None:
    data = yaml.safe_load(DATA.read_text())
    data["arms"][0]["links"][1]["joint"]["torque"] = 0.7  # a constant joint torque too
    topology = parse_topology(yaml.safe_dump(data), "sprung_five_bar.yaml")
    built = build_model(topology)
    F = built.functions
    num = NumericModel(topology)
    for q, qd, tau in consistent_states(topology, seed=7, n=4):
        T = F["joint_forces"](q, qd, tau, []).full().ravel()
        np.testing.assert_allclose(T, num.joint_forces(q, qd, tau), rtol=1e-12, atol=1e-12)


def test_loads_obey_newton_with_forces_on_them() -> None:
    """Sum of grasp forces + element forces on the load + weight = m a_com (reference a)."""
    from soagen.reference.numeric_closure import ClosedChainNumeric

    topology, built = load()
    F = built.functions
    ref = ClosedChainNumeric(topology)
    num = NumericModel(topology)
    mass = 0.1  # pin_body
    g = np.array([0.0, -9.81, 0.0])
    for q, qd, tau in consistent_states(topology, seed=8, n=3):
        _, alpha, _ = ref.forward_dynamics(q, qd, tau)
        wrenches = F["grasp_wrenches"](q, qd, tau, []).full().T
        pushes = [
            f
            for element, (_, _, forces) in zip(
                topology.forces, num.element_point_forces(q, qd, tau), strict=True
            )
            for end, f in zip(element.ends, forces, strict=True)
            if end.body == "pin_body"
        ]
        forces = wrenches[:, 3:]
        # the planar loop's out-of-plane force is split by a self-stress: NaN, as named
        unknown = [f"F_grasp.{topology.loads[0].name}.{g.arm}.{c}"
                   for g in topology.loads[0].grasps for c in ("fx", "fy", "fz")]  # fmt: skip
        named = np.array([u in built.indeterminate for u in unknown]).reshape(-1, 3)
        assert np.array_equal(np.isnan(forces), named)
        known = ~named.any(axis=0)
        assert known.sum() == 2  # the in-plane directions x, y
        total = forces[:, known].sum(axis=0) + sum(pushes)[known] + mass * g[known]
        np.testing.assert_allclose(total, mass * alpha[0, 3:][known], rtol=1e-9, atol=1e-9)
