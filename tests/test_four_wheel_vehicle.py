"""The four-wheel full-suspension vehicle (examples/four_wheel_vehicle.yaml).

Reference: ../shared/specs/four_wheel_vehicle.md (its numbers are in the topology file).
Checked against things not derived from the generated code: the independent numpy KKT
solution (soagen.reference.numeric_closure) at random states, on bumps and along scenario V2; the
static wheel loads by hand (whole-vehicle statics); modal frequencies by hand from the
spring rates; energy conservation without damping and input; the steering linkage's
Ackermann curve.
"""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from soagen.model.parse import parse_topology
from soagen.pipeline import build_checked
from soagen.runtime.model import GeneratedModel, load_model
from soagen.runtime.scenario import run
from soagen.runtime.scenario_file import input_values, load_scenario
from soagen.validate import Comparison, compare_state, loads_welded_to_carriers, validate
from tests import vehicle_hand
from tests.checks import largest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location(
    "four_wheel_vehicle_report", ROOT / "examples" / "four_wheel_vehicle_report.py"
)
assert _spec is not None and _spec.loader is not None
report = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(report)
TOPOLOGY = ROOT / "examples" / "four_wheel_vehicle.yaml"
SCENARIOS = ROOT / "examples" / "scenarios"
WHEELS = ("fl", "fr", "rl", "rr")

# the spec's numbers (../shared/specs/four_wheel_vehicle.md), for the hand calculations
G = 9.81
M_CHASSIS, IXX, IYY = 1200.0, 400.0, 1800.0
M_UNSPRUNG = 25.0 + 15.0  # carrier + wheel, each corner
M_TIE, L_STEER = 1.0, 0.15
A, B, TRACK, H_CG, L_ARM = 1.1, 1.5, 1.5, 0.55, 0.4
K_FRONT, K_REAR, K_TIRE_Z, K_TIRE_XY = 25000.0, 22000.0, 200000.0, 150000.0


@pytest.fixture(scope="module")
def model() -> GeneratedModel:
    return load_model(ROOT / "generated" / "four_wheel_vehicle")


def topology_with(**defaults: float):  # type: ignore[no-untyped-def]
    """The vehicle's topology with some parameter defaults changed (e.g. bump=0.02)."""
    text = TOPOLOGY.read_text(encoding="utf-8")
    for name, value in defaults.items():
        head = f"  {name}: {{value: "
        start = text.index(head) + len(head)
        end = text.index(",", start)
        text = text[:start] + repr(float(value)) + text[end:]
    return parse_topology(text, str(TOPOLOGY))


def test_dof_table(model: GeneratedModel) -> None:
    """36 joint DOF + 8 pseudo; 29 closure and lock rows, all independent; 15 free."""
    assert model.info["dof"] == {
        "joints": 36,
        "pseudo": 8,
        "total": 44,
        "dependent": 21,
        "independent": 15,
    }
    assert model.info["closure"]["rows"] == 29 and model.info["closure"]["rank"] == 29
    assert len(model.info["names"]["contacts"]) == 8  # (x, y) of four tire contacts


@pytest.mark.parametrize("bump", [0.0, 0.02])
def test_matches_the_independent_kkt_solution(bump: float) -> None:
    """Random consistent states and a 0.05 s trajectory, flat and on the bumps of V2."""
    topology = topology_with(bump=bump)
    result = validate(topology, build_checked(topology), states=6, duration=0.05)
    assert result.worst() < 1e-10, result.table(1e-10)  # reached 1.2e-12


def test_matches_the_kkt_solution_along_scenario_v2(model: GeneratedModel) -> None:
    """States of V2 (10 m/s on the bumps, the drive holding speed): every 20th step."""
    from soagen.reference.numeric import NumericModel
    from soagen.reference.numeric_closure import ClosedChainNumeric

    scenario = load_scenario(SCENARIOS / "four_wheel_vehicle_V2.yaml", model)
    result = run(model, dataclasses.replace(scenario, duration=0.5))
    topology = topology_with(bump=0.02)
    built = build_checked(topology)
    tree = NumericModel(loads_welded_to_carriers(topology))
    closed = ClosedChainNumeric(topology)
    out, n = Comparison(), model.info["sizes"]["q"]
    for t, x in zip(result.trajectory.t[::20], result.trajectory.x[::20], strict=True):
        tau = input_values(model, scenario, float(t), x)
        compare_state(built, topology, (x[:n], x[n:], tau), tree, closed, out)
    assert out.worst() < 1e-10, out.table(1e-10)


@pytest.fixture(scope="module")
def static(model: GeneratedModel) -> tuple[np.ndarray, list[float]]:
    return report.static_state(model)


def hand_normal_forces() -> tuple[float, float]:
    """Each front and each rear tire's load (N) by the whole vehicle's statics.

    Vertical forces at the contacts under the wheel centres (x = a, -b) carry the weights:
    chassis at x = 0, each corner's carrier and wheel at its wheel, and the tie rod at the
    steering arms' ends, l_steer behind the kingpins towards the rear axle's centre.
    """
    x_tie = A - L_STEER * (A + B) / np.hypot(A + B, TRACK / 2)
    total = G * (M_CHASSIS + 4 * M_UNSPRUNG + M_TIE)
    front_pair = G * (M_CHASSIS * B + 2 * M_UNSPRUNG * (A + B) + M_TIE * (x_tie + B)) / (A + B)
    return front_pair / 2, (total - front_pair) / 2


def test_static_wheel_loads_after_v1_equal_the_hand_calculation(
    model: GeneratedModel, static: tuple[np.ndarray, list[float]]
) -> None:
    x, p = static
    n = model.info["sizes"]["q"]
    qdd = np.asarray(model.functions["fd"](x[:n], x[n:], np.zeros(5), p)).ravel()
    # at rest: 1.5e-5 rad/s^2 is left along the free rolling direction (no stiffness
    # there for the Newton steps to act on: the last tire-x preload rolls it very slowly)
    assert np.abs(qdd).max() < 1e-4
    forces = np.asarray(model.functions["contact_forces"](x[:n], x[n:], np.zeros(5), p)[0])
    front, rear = hand_normal_forces()  # 3792.82 N, 2882.89 N
    normal = forces[2]
    assert np.allclose(normal, [front, front, rear, rear], rtol=1e-5)  # reached 8e-7
    assert np.abs(forces[:2]).max() < 1e-3 * front  # no tangential load at rest
    # the design: suspension arms horizontal at the static load
    names = model.info["names"]["q"]
    assert largest(abs(x[names.index(f"susp_{w}")]) for w in WHEELS) < 2e-3


def hand_frequencies() -> dict[str, float]:
    """Natural frequencies (Hz) by the hand models of tests.vehicle_hand.

    Wheel hop: carrier and wheel, the carrier pitching with its arm (+ I_carrier / L^2).
    """
    return vehicle_hand.hand_frequencies(vehicle_hand.Vehicle(
        sprung=M_CHASSIS, Ixx=IXX, Iyy=IYY, h=H_CG, a=A, b=B, track=TRACK, k_front=K_FRONT,
        k_rear=K_REAR, k_tire_z=K_TIRE_Z, k_tire_xy=K_TIRE_XY,
        m_hop=M_UNSPRUNG + 0.5 / L_ARM**2))  # fmt: skip


def test_modes_at_static_equilibrium_match_the_hand_estimates(
    model: GeneratedModel, static: tuple[np.ndarray, list[float]]
) -> None:
    """Linearised with CasADi Jacobians of ode_ind; modes told apart by their shapes."""
    x, p = static
    found = report.identified_modes(model, x, p)
    hand = hand_frequencies()  # bounce 1.295, pitch 1.453, roll 1.134, sway 5.04, hop 11.5
    assert set(found) == set(hand), found
    for key, f in hand.items():  # reached: body 1.2-3.3 %, hop 2.6-3.8 %
        assert found[key] == pytest.approx(f, rel=0.05), (key, found[key], f)


def test_energy_is_conserved_without_damping_and_input(model: GeneratedModel) -> None:
    """15 m/s with a steering and suspension disturbance, all dampers and resistance off."""
    scenario = load_scenario(SCENARIOS / "four_wheel_vehicle_V1.yaml", model)
    names = model.info["names"]
    q0 = dict(scenario.q0)
    q0.update({"tire_z_fl": -0.015, "tire_z_fr": -0.02, "tire_z_rl": -0.0144,
               "tire_z_rr": -0.01, "steer_fl": 0.03})  # fmt: skip
    spin = 15.0 / 0.3
    qd0 = {f"drive_{w}": spin for w in WHEELS} | {f"wheel_{w}_spin": spin for w in WHEELS}
    qd0["susp_fl"] = 0.3
    off = {k: 0.0 for k in ("c_front", "c_rear", "c_tire_z", "c_tire_xy", "f_roll", "c_servo")}
    scenario = dataclasses.replace(scenario, duration=2.0, rtol=1e-10, atol=1e-10,
                                   q0=q0, qd0=qd0, parameters=off, outputs={})  # fmt: skip
    result = run(model, scenario)
    n = len(names["q"])
    E = np.array([sum(float(e) for e in model.functions["energy"](x[:n], x[n:], result.p))
                  for x in result.trajectory.x])  # fmt: skip
    E_kin = np.array([float(model.functions["energy"](x[:n], x[n:], result.p)[0])
                      for x in result.trajectory.x])  # fmt: skip
    assert E_kin.max() - E_kin.min() > 500.0  # energy moves between kinetic and potential
    assert np.abs(E - E[0]).max() < 2e-8 * abs(E[0])  # reached 8.7e-9 over 2 s


def test_steering_linkage_is_near_ackermann(
    model: GeneratedModel, static: tuple[np.ndarray, list[float]]
) -> None:
    """cot(d_out) - cot(d_in) = track / wheelbase: exact for small angles, 2 deg at 30."""
    x, p = static
    curve = report.ackermann_curve(model, x[: model.info["sizes"]["q"]], p)
    inner, outer = curve[:, 0], curve[:, 1]
    ideal = np.arctan(1 / (1 / np.tan(inner) + TRACK / (A + B)))
    error = np.degrees(outer - ideal)
    assert np.all(outer < inner)  # the outer wheel turns less
    assert abs(error[inner <= np.radians(1.0)]).max() < 0.01  # reached 0.005 deg at 1 deg
    assert 1.8 < error[-1] < 2.2  # reached 1.97 deg at 30 deg (outer steers too much)


@pytest.mark.parametrize(
    ("name", "lift_off", "rolled_over"),
    [("V3", (1.45, 1.52), (1.6, 1.8)), ("V4", (0.40, 0.45), (0.55, 0.65))],
)
def test_manoeuvres_report_the_lift_off_and_stop_at_the_roll_over(
    model: GeneratedModel, tmp_path: Path, name: str, lift_off: tuple, rolled_over: tuple
) -> None:
    """V3 and V4 run; the LTR reaches -1 after the first lift-off, which is reported.

    (The no-slip tires turn the vehicle kinematically, so both manoeuvres roll it over:
    docs/four_wheel_vehicle.md. Times as measured, to 0.05 s.)
    """
    from soagen.runtime.outputs import airborne_intervals, describe, write_outputs

    scenario = load_scenario(SCENARIOS / f"four_wheel_vehicle_{name}.yaml", model)
    result = run(model, scenario)
    csv_path, _ = write_outputs(result, tmp_path)
    report = describe(result, {"csv": csv_path})
    assert rolled_over[0] < result.trajectory.t[-1] < rolled_over[1]
    assert "stopped at t = " in report and "off the ground" in report
    table = np.genfromtxt(csv_path, delimiter=",", names=True)
    first = min(
        spans[0][0]
        for w in WHEELS
        if (spans := airborne_intervals(table["t"], table[f"{w}_normal"]))
    )
    assert lift_off[0] < first < lift_off[1]
    normal = {w: table[f"{w}_normal"] for w in WHEELS}  # the model's LTR output is
    by_hand = (normal["fl"] + normal["rl"] - normal["fr"] - normal["rr"]) / sum(normal.values())
    assert np.abs(table["LTR"] - by_hand).max() < 1e-9  # the spec's formula (CSV: 12 digits)
    assert table["LTR"].min() == pytest.approx(-1.0, abs=1e-9)  # a side carries nothing


def test_v2_bumps_keep_every_wheel_on_the_ground_at_speed(
    model: GeneratedModel, tmp_path: Path
) -> None:
    """The whole of V2 (5 s): loads 1904-4763 N, speed held at 10 m/s to 0.6 %."""
    from soagen.runtime.outputs import write_outputs

    result = run(model, load_scenario(SCENARIOS / "four_wheel_vehicle_V2.yaml", model))
    table = np.genfromtxt(write_outputs(result, tmp_path)[0], delimiter=",", names=True)
    normal = np.array([table[f"{w}_normal"] for w in WHEELS])
    assert 1800 < normal.min() and normal.max() < 4900
    assert np.all(np.abs(table["speed"] - 10.0) < 0.06)
    assert np.abs(table["LTR"]).max() < 1e-5  # straight ahead: no side loads the other


def test_ltr_is_defined_on_the_ground_and_nan_in_the_air(
    model: GeneratedModel, static: tuple[np.ndarray, list[float]]
) -> None:
    """LTR at rest is 0 (symmetric loads); with every tire 0.2 m off the ground it is NaN.

    Lifting every tire link by the same 0.2 m moves all four tips alike, so the closure
    still holds; the unilateral tire springs then carry nothing and LTR's denominator is
    round-off, which must not read as a load transfer (it read -4.58 before).
    """
    x, p = static
    n, names = model.info["sizes"]["q"], model.info["names"]["q"]
    ltr = model.info["names"]["outputs"].index("LTR")
    u = np.zeros(model.info["sizes"]["tau"])
    at_rest = float(np.asarray(model.functions["outputs"](x[:n], x[n:], u, p)).ravel()[ltr])
    assert abs(at_rest) < 1e-12  # reached 1.7e-15
    lifted = x.copy()
    for w in WHEELS:
        lifted[names.index(f"tire_z_{w}")] += 0.2
    assert np.abs(np.asarray(model.functions["closure"](lifted[:n], p)[0])).max() < 1e-9
    normal = np.asarray(model.functions["contact_forces"](lifted[:n], lifted[n:], u, p)[0])[2]
    assert np.all(np.isfinite(normal)) and np.abs(normal).max() < 1.0
    y = np.asarray(model.functions["outputs"](lifted[:n], lifted[n:], u, p)).ravel()
    assert np.isnan(y[ltr])
