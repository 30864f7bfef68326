"""The Magic Formula slip tire end to end: generated model against the numpy reference and physics.

System: tests/data/slip_tire_cart.yaml, a body on two wheels whose point-contact tires use
``law: magic_formula`` (docs/topology.md, "Tire laws"). Checked against things not derived
from the generated code: the independent numpy reference (soagen.reference: its own
implementation of the law, the patch's sliding in its q_dot, the KKT closed-chain
dynamics) at random loaded, slipping states; the kinematics (the wheel centre's
position, differentiated along q_dot, moves with the wheel's velocity: the slide moved
from the deflection to the contact is consistent); the energy balance with the friction
work of sliding and the deflection work accounted for; a hand calculation of a wheel
pushed sideways (steady sliding at F_y = mu N).
Measured (this machine): reference agreement 1.0e-14 relative on the cart, 1.0e-11 on the
slip-tired vehicle along V3; kinematic consistency 2.0e-16; energy balance 1.5e-11 of E
over 2 s (the tires' work 0.93 % of E); the pushed cart's |F_y / (mu N)| - 1 = -3.6e-6 at 1 s,
its acceleration 0.15 % above the hand value (F_y still 3.6e-6 short of mu N).
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from soagen.codegen.build import BuiltModel
from soagen.model.parse import load_topology, parse_topology
from soagen.model.topology import Topology
from soagen.pipeline import build_checked
from soagen.reference.numeric_closure import ClosedChainNumeric
from soagen.runtime.integrate import ClosureProjection
from tests.checks import rel_err, worst

ROOT = Path(__file__).resolve().parents[1]
CART = ROOT / "tests" / "data" / "slip_tire_cart.yaml"


def cart_topology(**defaults: float) -> Topology:
    """The slip-tire cart with some parameter defaults changed (e.g. C_y=1.0)."""
    text = CART.read_text(encoding="utf-8")
    for name, value in defaults.items():
        head = f"  {name}: {{value: "
        start = text.index(head) + len(head)
        end = text.index(",", start) if "," in text[start : text.index("\n", start)] else None
        end = end if end is not None else text.index("}", start)
        text = text[:start] + repr(float(value)) + text[end:]
    return parse_topology(text, str(CART))


@cache
def cart(defaults: tuple[tuple[str, float], ...] = ()) -> tuple[Topology, BuiltModel]:
    topology = cart_topology(**dict(defaults)) if defaults else load_topology(CART)
    return topology, build_checked(topology)


def index(topology: Topology) -> dict[str, int]:
    return {name: i for i, name in enumerate(topology.position_names)}


def loaded_state(
    topology: Topology,
    built: BuiltModel,
    rng: np.random.Generator,
    speed: float = 2.0,
    still: bool = False,
) -> np.ndarray:
    """A consistent state x = [q; qd] with both tires pressed, deflected and slipping.

    Both wheels upright at one heading psi, the axle 0.6 m long across it, random tire
    deflections (a few mm, the vertical ones pressed by about the static load), rolling
    forward at ``speed`` with random tire rates, then held on the closure. ``still``: at
    rest, undeflected, the vertical tires at the static load.
    """
    p = [par.default for par in topology.parameters]
    at, n = index(topology), len(topology.position_names)
    q, qd = np.zeros(n), np.zeros(len(topology.state_names))
    psi, pitch, r = (0.0, 0.0, 0.25) if still else (rng.uniform(-0.5, 0.5), 0.1, 0.25)
    lateral = np.array([-np.sin(psi), np.cos(psi)])
    z = -12.0 * 9.81 / 2 / 40000.0 if still else -0.0015 + rng.uniform(-5e-4, 5e-4)
    centre = {"l": np.array([1.0, 2.0]), "r": np.array([1.0, 2.0]) - 0.6 * lateral}
    for side, arm, wheel in (("l", "left", "wheel_left"), ("r", "right", "wheel_right")):
        d = np.zeros(2) if still else rng.uniform(-5e-3, 5e-3, 2)
        q[at[f"tire_x_{side}"]], q[at[f"tire_y_{side}"]], q[at[f"tire_z_{side}"]] = *d, z
        q[at[f"{wheel}_heading"]] = psi
        q[at[f"{wheel}_spin"]] = spin = 0.0 if still else rng.uniform(-3, 3)
        q[at[f"hub_{arm}"]] = spin - pitch
        q[at[f"{arm}_contact_x"]], q[at[f"{arm}_contact_y"]] = centre[side] - d
        if still:
            continue
        for axis in ("x", "y"):
            qd[at[f"tire_{axis}_{side}"]] = rng.uniform(-0.2, 0.2)
        qd[at[f"{wheel}_spin"]] = speed / r + rng.uniform(-1, 1)
        qd[at[f"{wheel}_heading"]] = 0.3
    x, _ = ClosureProjection(built.functions["closure"], p)(np.concatenate([q, qd]))
    pressed = [x[at[f"tire_z_{s}"]] for s in "lr"]
    assert max(pressed) < 0.0, pressed  # both tires carry load
    return x


def reference_xdot(closed: ClosedChainNumeric, x: np.ndarray, tau: np.ndarray) -> np.ndarray:
    n = closed.tree.nq
    q, qd = x[:n], x[n:]
    return np.concatenate(
        [closed.tree.position_rates(q, qd), closed.forward_dynamics(q, qd, tau)[0]]
    )


@pytest.mark.parametrize("bump", [0.0, 0.001])
def test_ode_and_contact_forces_match_the_numpy_reference(bump: float) -> None:
    """At 6 random loaded, slipping states: xdot, contact forces and tire_slip to 1e-9.

    Flat, and on a terrain (1 mm waves 0.5 m long, sampled under the wheel's contact
    point P' = G + d and moving with it).
    """
    topology, built = cart((("bump", bump),)) if bump else cart()
    F, p = built.functions, [par.default for par in topology.parameters]
    closed = ClosedChainNumeric(topology)
    rng = np.random.default_rng(16)
    n, errors, sliding = len(topology.position_names), [], []
    for _ in range(6):
        x = loaded_state(topology, built, rng)
        tau = rng.uniform(-2, 2, 2)
        q, qd = x[:n], x[n:]
        xdot = F["ode"](x, tau, p).full().ravel()
        errors.append(rel_err(xdot, reference_xdot(closed, x, tau)))
        forces = F["contact_forces"](q, qd, tau, p)[0].full()
        errors.append(rel_err(forces, closed.contact_forces(q, qd, tau)))
        states = closed.tree.tire_states(q, qd)
        got = F["tire_slip"](q, qd, p)
        errors.append(rel_err(got[0].full(), np.array([s.force for s in states]).T))
        errors.append(rel_err(got[2].full(), np.array([s.slide for s in states]).T))
        # massless tire links: the horizontal contact force is the law's force
        errors.append(rel_err(forces[:2], got[0].full()))
        sliding.append(np.abs(got[2].full()).max())
    assert worst(errors) < 1e-9, errors  # reached 1.0e-14
    assert min(sliding) > 1e-3  # the states do slide (m/s), the comparison sees the law


def test_the_bodies_move_with_their_velocity_while_the_patches_slide() -> None:
    """d/dt of each arm tip's world position along q_dot is the tree's tip velocity (1e-12).

    The slide is taken off the deflection and put on the contact point, so G + d, and with
    it every body, moves with the tree's velocity; forgetting either half breaks this.
    """
    topology, built = cart()
    F, p = built.functions, [par.default for par in topology.parameters]
    n = len(topology.position_names)
    q_sym, qd_sym = ca.SX.sym("q", n), ca.SX.sym("qd", len(topology.state_names))
    tips = ca.vec(F["kinematics"](q_sym, qd_sym, p)[2])  # p_tips, 3 x arms
    dp_dq = ca.Function("dp", [q_sym, qd_sym], [ca.jacobian(tips, q_sym)])
    rng = np.random.default_rng(3)
    errors, slides = [], []
    for _ in range(3):
        x = loaded_state(topology, built, rng)
        q, qd = x[:n], x[n:]
        q_dot = F["position_rates"](q, qd, p).full().ravel()
        twists = F["kinematics"](q, qd, p)[4].full().reshape(-1, 6)  # [omega; v] per arm
        errors.append(rel_err(dp_dq(q, qd).full() @ q_dot, twists[:, 3:].ravel()))
        slides.append(np.abs(F["tire_slip"](q, qd, p)[2].full()).max())
    assert worst(errors) < 1e-12, errors  # reached 2.0e-16
    assert min(slides) > 1e-3


VEHICLE = ROOT / "examples" / "four_wheel_vehicle.yaml"
SLIP_LAW = (
    "law: {{type: magic_formula, springs: [tire_x_{w}, tire_y_{w}], mu: mu, C_x: C_x, "
    "C_y: C_y, K_x: K_x, K_y: {K_y}, load_floor: N_0}}"
)
SLIP_PARAMETERS = """  mu: {value: 0.9, description: peak friction}
  C_x: {value: 1.65}
  C_y: {value: 1.3}
  K_x: {value: 30.0, description: longitudinal slip stiffness per unit load}
  K_y_front: {value: 12.0, description: cornering stiffness per unit load (per rad)}
  K_y_rear: {value: 20.0}
  N_0: {value: 100.0, unit: N, description: load floor}
"""


def slip_vehicle_text() -> str:
    """The paper's vehicle (examples/four_wheel_vehicle.yaml) with the spec's slip tires.

    Each rolling base gets ``law: magic_formula`` on its tire_x, tire_y springs with the
    spec's data (mu 0.9, C_x 1.65, C_y 1.3, K_x = 30 N, K_y = 12 N front, 20 N rear);
    everything else is the example's, read from its file.
    """
    text = VEHICLE.read_text(encoding="utf-8")
    text = text.replace("parameters:\n", "parameters:\n" + SLIP_PARAMETERS, 1)
    for w in ("fl", "fr", "rl", "rr"):
        head = f"tire: tire_z_{w}, "
        start = text.index(head)
        end = text.index("}}", start)
        K_y = "K_y_front" if w[0] == "f" else "K_y_rear"
        text = text[:end] + ", " + SLIP_LAW.format(w=w, K_y=K_y) + text[end:]
    return text


def test_slip_vehicle_matches_the_numpy_reference_along_a_step_steer(tmp_path: Path) -> None:
    """The paper's vehicle on slip tires, scenario V3 to 1.3 s (0.3 s after the step).

    At every 40th output state: xdot (sliding in q_dot, KKT accelerations), contact
    forces and the tire_slip outputs against the reference (compare_state), to 1e-9.
    """
    import dataclasses

    from soagen.pipeline import generate
    from soagen.reference.numeric import NumericModel
    from soagen.runtime.model import load_model
    from soagen.runtime.scenario import run
    from soagen.runtime.scenario_file import input_values, load_scenario
    from soagen.validate import Comparison, compare_state, loads_welded_to_carriers

    source = tmp_path / "four_wheel_vehicle_slip.yaml"
    source.write_text(slip_vehicle_text(), encoding="utf-8")
    generate(source, tmp_path / "model")
    model = load_model(tmp_path / "model")
    scenario = load_scenario(ROOT / "examples" / "scenarios" / "four_wheel_vehicle_V3.yaml", model)
    result = run(model, dataclasses.replace(scenario, duration=1.3), progress=False)
    assert result.incomplete is None
    topology = load_topology(source)
    built = build_checked(topology)
    tree = NumericModel(loads_welded_to_carriers(topology))
    closed = ClosedChainNumeric(topology)
    out, n = Comparison(), model.info["sizes"]["q"]
    states = list(zip(result.trajectory.t, result.trajectory.x, strict=True))[::40]
    for t, x in states:
        tau = input_values(model, scenario, float(t), x)
        compare_state(built, topology, (x[:n], x[n:], tau), tree, closed, out)
        xdot = model.functions["ode"](x, tau, result.p).full().ravel()
        out.add("ode xdot", xdot, reference_xdot(closed, x, tau))
    assert out.worst() < 1e-9, out.table(1e-9)  # reached 1.0e-11 (grasp wrenches)
    x = result.trajectory.x[-1]
    alpha = model.functions["tire_slip"](x[:n], x[n:], result.p)[1].full()[1]
    assert np.all(np.abs(alpha) > 5e-3), alpha  # every tire slips in the turn


@pytest.fixture(scope="module")
def cart_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The slip-tire cart generated into a folder, its C compiled for ctypes calls."""
    from soagen.pipeline import generate
    from soagen.runtime.model import compile_fast_library

    folder = tmp_path_factory.mktemp("slip_cart") / "model"
    generate(CART, folder)
    compile_fast_library(folder, folder.parent / "libcart.so")
    return folder


def test_energy_balance_with_the_friction_work_of_sliding(cart_folder: Path) -> None:
    """2 s of a turning, slipping cart: E + work of the tires (sliding + deflection) = E(0).

    No input, no vertical tire damping (the unilateral spring is then conservative), the
    horizontal damping c_xy inside the law. The tire work is integrated with the state
    (P_slide + P_deflection from the generated tire_slip; the generated C through
    ctypes, ~20k steps); held to 1e-7 of E.
    """
    from soagen.runtime.model import FastFunction, load_model

    model = load_model(cart_folder)
    lib = cart_folder.parent / "libcart.so"
    ode, tires, energy = (
        FastFunction(lib, model.functions[k]) for k in ("ode", "tire_slip", "energy")
    )
    topology, built = cart()
    names = [par.name for par in topology.parameters]
    p = np.array(
        [
            0.0 if name == "c_z" else par.default
            for name, par in zip(names, topology.parameters, strict=True)
        ]
    )
    n = len(topology.position_names)
    x0 = loaded_state(topology, built, np.random.default_rng(5), speed=3.0)
    tau = np.zeros(2)
    calls = [0]

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        calls[0] += 1  # a broken law (e.g. anti-relaxation) must fail, not take hours
        assert calls[0] < 100_000, "the integration runs away"
        x = y[:-1]
        out = tires(x[:n], x[n:], p)
        work = float(np.sum(out[3]) + np.sum(out[4]))
        return np.append(ode(x, tau, p)[0], work)

    sol = solve_ivp(rhs, (0.0, 2.0), np.append(x0, 0.0), method="DOP853", rtol=1e-10,
                    atol=1e-10, t_eval=np.linspace(0.0, 2.0, 41))  # fmt: skip
    assert sol.success
    E = np.array([float(np.sum([e[0] for e in energy(y[:n], y[n:-1], p)])) for y in sol.y.T])
    W = sol.y[-1]
    slide = [float(np.sum(tires(y[:n], y[n:-1], p)[3])) for y in sol.y.T]
    assert W[-1] > 5e-3 * abs(E[0]) and min(slide) >= 0.0  # friction work done, never negative
    balance = np.abs(E + W - E[0]).max() / abs(E[0])
    assert balance < 1e-7, balance  # reached 1.4e-11 (the tires' work: 0.93 % of E)


def test_a_wheel_pushed_sideways_slides_at_the_friction_limit() -> None:
    """The cart at rest pushed sideways by 1.5 mu m g: it slides, each F_y = -mu N (1e-4).

    Hand calculation: with C_y = 1 the formula rises monotonically to D = mu N, so a
    steady sideways slide (V_x = 0, |V_x| -> v_0, slip v / v_0 large) has F_y -> -mu N
    at every wheel, whatever the load transfer; the body accelerates at
    (1.5 - 1) mu g = 4.41 m/s^2.
    """
    m, g = 12.0, 9.81
    push = 1.5 * 0.9 * m * g
    topology, built = cart((("C_y", 1.0), ("push", push)))
    F, p = built.functions, [par.default for par in topology.parameters]
    n = len(topology.position_names)
    x0 = loaded_state(topology, built, np.random.default_rng(1), speed=0.0, still=True)
    tau = np.zeros(2)
    sol = solve_ivp(lambda _t, x: F["ode"](x, tau, p).full().ravel(), (0.0, 1.0), x0,
                    method="DOP853", rtol=1e-9, atol=1e-9, t_eval=[0.8, 1.0])  # fmt: skip
    assert sol.success
    x = sol.y[:, -1]
    forces = F["contact_forces"](x[:n], x[n:], tau, p)[0].full()
    lateral, normal = forces[1], forces[2]
    assert np.all(np.abs(lateral / (-0.9 * normal) - 1.0) < 1e-4), (lateral, normal)  # 3.6e-6
    assert abs(normal.sum() / (m * g) - 1.0) < 1e-3
    at = index(topology)
    y_dot = sol.y[n + at["tire_y_l"]]  # the wheel's ground point (spin 0: the body) moves
    accel = (y_dot[1] - y_dot[0]) / 0.2
    assert abs(accel / (0.5 * 0.9 * g) - 1.0) < 5e-3, accel  # reached 1.5e-3


def test_simulation_csv_has_each_slip_tires_columns(cart_folder: Path) -> None:
    """A generated slip model names its slip tires; the CSV row carries their slip columns."""
    from soagen.runtime.columns import output_columns, output_row
    from soagen.runtime.model import load_model

    model = load_model(cart_folder)
    assert model.info["names"]["slip_tires"] == ["left", "right"]
    assert "tire_slip" in model.functions
    topology, built = cart()
    x = loaded_state(topology, built, np.random.default_rng(2))
    columns, row = output_columns(model), output_row(model, x, [0.0, 0.0], model.parameter_defaults)
    assert len(columns) == len(row)
    values = dict(zip(columns, row, strict=True))
    n = len(topology.position_names)
    slip = model.functions["tire_slip"](x[:n], x[n:], model.parameter_defaults)
    assert values["right_alpha"] == float(slip[1][1, 1])
    assert values["left_slide_y"] == float(slip[2][1, 0])
    assert values["left_P_slide"] >= 0.0 and values["right_P_slide"] >= 0.0
