"""The wishbone vehicle (examples/vehicle/four_wheel_vehicle_wishbone.yaml), slip tires.

Reference: ../shared/specs/four_wheel_vehicle.md, "Beyond the paper". Checked against
things not derived from the generated code: the suspension's design properties (caster,
camber and toe of a parallelogram linkage do not change with travel; the Ackermann
condition to first order), each check also run on a broken geometry to see it fail;
whole-vehicle statics and the modal frequencies by hand; the linear bicycle model and
the quasi-static load transfer by hand for the steady turn V3; the friction limit mu g
for V4; the spec's understeer gradient for the first seconds of V5.

The model is generated once per run into a temporary folder (25 s of CPU; it is not
committed: its folder is 260 MB) and the scenarios run with the Python runtime at about
0.05 s of model time per second, so the long runs (V2's 5 s, V5's 40 s, the energy
balance's 2 s) run outside CI (``python3
examples/vehicle/four_wheel_vehicle_wishbone_report.py MODEL --scenarios``) and here only
their first seconds. The module took 35 min on this machine at a load average of ~13 on
2 cores (generation alone 6 min of wall time for 25 s of CPU); expect ~8-10 min idle.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from soagen.pipeline import generate
from soagen.runtime.model import GeneratedModel, load_model
from soagen.runtime.outputs import airborne_intervals, write_outputs
from soagen.runtime.scenario import run
from soagen.runtime.scenario_file import load_scenario
from tests import vehicle_hand
from tests.checks import largest, worst

ROOT = Path(__file__).resolve().parents[1]
HERE = ROOT / "examples" / "vehicle"
_spec = importlib.util.spec_from_file_location(
    "four_wheel_vehicle_wishbone_report", HERE / "four_wheel_vehicle_wishbone_report.py"
)
assert _spec is not None and _spec.loader is not None
report = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = report  # its dataclasses look their module up
_spec.loader.exec_module(report)
TOPOLOGY = HERE / "four_wheel_vehicle_wishbone.yaml"
SCENARIOS = HERE / "scenarios"
WHEELS = ("fl", "fr", "rl", "rr")

# the spec's numbers, for the hand calculations
G = 9.81
M_SPRUNG, M_CORNER = 1200.0, 15.0 + 15.0 + 5.0 + 5.0  # wheel, upright, two wishbones
M = M_SPRUNG + 4 * M_CORNER
A, B, TRACK, H_CG, L_WB = 1.1, 1.5, 1.5, 0.55, 0.35
K_TIRE_XY, MU = 150000.0, 0.9
K_FRONT, K_REAR = 25000.0, 22000.0  # N/m: wheel rates
IXX, IYY = 400.0, 1800.0  # kg m^2: the sprung mass's roll and pitch inertias
K_US = 1 / 12 - 1 / 20  # rad/g: the spec's understeer gradient (front 12 N/rad/N, rear 20)


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> GeneratedModel:
    folder = tmp_path_factory.mktemp("wishbone") / "model"
    generate(TOPOLOGY, folder)
    return load_model(folder)


@pytest.fixture(scope="module")
def static(model: GeneratedModel) -> tuple[np.ndarray, list[float]]:
    return report.static_state(model)


def test_dof_table(model: GeneratedModel) -> None:
    """65 joint DOF, no pseudo joints; 50 closure rows, all independent; 15 free."""
    assert model.info["dof"] == {
        "joints": 65,
        "pseudo": 0,
        "total": 65,
        "dependent": 50,
        "independent": 15,
    }
    assert model.info["closure"]["rows"] == 50 and model.info["closure"]["rank"] == 50


def hand_normal_forces() -> tuple[float, float]:
    """Each front and each rear tire's load (N) by the whole vehicle's statics.

    The sprung mass (chassis body, rack and rods: the body's centre of mass is placed so
    that theirs is at x = 0) and each corner's 40 kg at its wheel (the wishbones lie
    along y through the wheel centres, so their centres of mass are at the axle's x).
    """
    front_pair = G * (M_SPRUNG * B + 2 * M_CORNER * (A + B)) / (A + B)
    return front_pair / 2, (G * M - front_pair) / 2


def test_static_wheel_loads_after_v1_equal_the_hand_calculation(
    model: GeneratedModel, static: tuple[np.ndarray, list[float]]
) -> None:
    x, p = static
    n = model.info["sizes"]["q"]
    forces = np.asarray(model.functions["contact_forces"](x[:n], x[n:], np.zeros(5), p)[0])
    front, rear = hand_normal_forces()  # 3788.17 N, 2882.63 N
    assert np.allclose(forces[2], [front, front, rear, rear], rtol=3e-4)  # reached 9.0e-5
    assert np.abs(forces[:2]).max() < 1e-3 * front  # no tangential load at rest
    names = model.info["names"]["q"]  # the design: wishbones horizontal at the static load
    assert worst([abs(x[names.index(f"susp_{w}")]) for w in WHEELS]) < 1e-3  # reached 3.2e-4


def hand_frequencies() -> dict[str, float]:
    """The paper's vehicle's hand models (tests.vehicle_hand) with this vehicle's masses.

    The 1200 kg sprung mass on the wheel rates (k L^2 at the pivot: k at the wheel) in
    series with the tires, the roll centre on the ground (parallel horizontal wishbones);
    wheel hop: wheel and upright (30 kg) and each wishbone pivoting at the chassis (I_arm /
    L^2 + m / 4: 1.66 kg), the chassis held.
    """
    return vehicle_hand.hand_frequencies(vehicle_hand.Vehicle(
        sprung=M_SPRUNG, Ixx=IXX, Iyy=IYY, h=H_CG, a=A, b=B, track=TRACK, k_front=K_FRONT,
        k_rear=K_REAR, k_tire_z=200000.0, k_tire_xy=K_TIRE_XY,
        m_hop=15.0 + 15.0 + 2 * (0.05 / L_WB**2 + 5.0 / 4)))  # fmt: skip


def test_modes_at_static_equilibrium_match_the_hand_estimates(
    model: GeneratedModel, static: tuple[np.ndarray, list[float]]
) -> None:
    """Linearised with CasADi Jacobians of ode_ind (28 s of CPU); modes told apart by shape.

    Measured (Hz, model / hand): roll 1.121 / 1.134, bounce 1.310 / 1.295, pitch 1.464 /
    1.453, sway 4.879 / 5.046, hop front 12.563 / 13.079 (-3.9 %; the symmetric front
    hop is 12.774, -2.3 %), hop rear 12.640 / 12.992. Not compared: yaw on the horizontal
    tire springs 3.26 Hz, wheel spin against the longitudinal springs 20.7 Hz, and the
    steering, a real pair at +-0.016 rad/s: without its servo (a scenario input) the rack
    has no stiffness.
    """
    x, p = static
    found = report.identified_modes(model, x, p)
    hand = hand_frequencies()
    assert set(found) == set(hand), found
    for key, f in hand.items():  # reached: body 0.8-3.3 %, hop 2.7-3.9 %
        assert found[key] == pytest.approx(f, rel=0.05), (key, found[key], f)


def travel_curve(model: GeneratedModel, q: np.ndarray, p: list[float]) -> dict[str, np.ndarray]:
    return report.bump_curve(model, q, p, report.arm_angles(0.05, L_WB))


def test_caster_and_camber_change_less_than_half_a_degree_over_50_mm(
    model: GeneratedModel, static: tuple[np.ndarray, list[float]]
) -> None:
    """Equal parallel wishbones: the upright translates, so caster and camber stay."""
    x, p = static
    q = x[: model.info["sizes"]["q"]]
    curve = travel_curve(model, q, p)
    for w in WHEELS:
        travel, _, caster, camber = curve[w].T
        assert travel.min() < -0.0499 and travel.max() > 0.0499, w  # +-50 mm of travel
        assert worst(np.degrees(np.abs([*caster, *camber]))) < 0.5  # reached 8e-14 deg
        assert worst(np.degrees(np.abs([*caster, *camber]))) < 1e-9
    # broken on purpose: a 0.20 m upper arm over the 0.35 m lower one (a short-long-arm
    # suspension) gains 0.78 deg of camber at 50 mm of bump, which the check catches
    short = report.with_parameters(model, p, L_upper=0.2)
    camber = travel_curve(model, q, short)["fl"][:, 3]
    assert worst(np.degrees(np.abs(camber))) > 0.5


def test_bump_steer_and_roll_steer_are_small(
    model: GeneratedModel, static: tuple[np.ndarray, list[float]]
) -> None:
    """Tie rods as long as and parallel to the wishbones: no toe change with travel or roll."""
    x, p = static
    q = x[: model.info["sizes"]["q"]]
    curve = travel_curve(model, q, p)
    toe = [abs(v) for w in WHEELS for v in curve[w][:, 1]]
    assert worst(np.degrees(toe)) < 1e-6  # reached 1e-12 deg over +-50 mm
    roll, toes = report.roll_curve(model, q, p, report.arm_angles(0.05, L_WB))
    assert np.degrees(roll).max() > 3.5  # 3.8 deg of body roll relative to the wheels
    assert worst(np.degrees([abs(v) for w in WHEELS for v in toes[w]])) < 1e-6
    # broken on purpose: tie rods 0.25 m (inner joints 0.10 m outboard of the ideal)
    # toe the front wheels by ~0.1 deg at 50 mm of bump
    short = report.with_parameters(model, p, L_tie=0.25)
    bent = travel_curve(model, q, short)
    assert worst(np.degrees([abs(v) for v in bent["fl"][:, 1]])) > 0.05


def test_steering_linkage_is_near_ackermann(
    model: GeneratedModel, static: tuple[np.ndarray, list[float]]
) -> None:
    """cot(d_out) - cot(d_in) = track / wheelbase: exact to first order (arms at the rear axle)."""
    x, p = static
    curve = report.ackermann_curve(model, x[: model.info["sizes"]["q"]], p,
                                   np.linspace(0.0, 0.08, 81)[1:])  # fmt: skip
    assert np.all(curve[:, 2] < curve[:, 1])  # the outer wheel turns less
    table = report.ackermann_table(curve, TRACK, A + B)
    errors = np.degrees([outer - best for _, outer, best in table])
    assert abs(errors[0]) < 0.01  # at 1 deg of inner angle
    assert curve[:, 1].max() > np.radians(30)


def run_scenario(model: GeneratedModel, name: str, tmp_path: Path, **changes: object):  # type: ignore[no-untyped-def]
    scenario = load_scenario(SCENARIOS / f"four_wheel_vehicle_wishbone_{name}.yaml", model)
    result = run(model, dataclasses.replace(scenario, **changes))
    csv_path, _ = write_outputs(result, tmp_path)
    return result, np.genfromtxt(csv_path, delimiter=",", names=True)


def lateral_acceleration(table: np.ndarray) -> np.ndarray:
    return report.lateral_acceleration(table, M)  # type: ignore[no-any-return]


def centre_speed(table: np.ndarray) -> np.ndarray:
    return report.centre_speed(table)  # type: ignore[no-any-return]


def bicycle_ay(v: float, delta: float) -> float:
    """The linear bicycle model's steady a_y = v^2 d / (L + K_us v^2 / g) (the spec's)."""
    return v**2 * delta / (A + B + K_US * v**2 / G)


def quasi_static_ltr(a_y: float, roll: float) -> float:
    """|LTR| by hand: 2 h a_y / (t g) plus the lateral shift of the weight (rolled body, tires).

    h = 0.518 m, the whole vehicle's centre of mass (sprung 1200 kg at 0.55 m, each
    corner's 40 kg at its wheel centre, 0.281 m); the sprung centre of mass moves outward
    by h_cg * roll (parallel horizontal wishbones: the roll centre is on the ground), and
    everything by the tires' mean lateral deflection M a_y / (4 k_xy).
    """
    h = (M_SPRUNG * H_CG + 4 * M_CORNER * 0.281) / M
    shift = M_SPRUNG * H_CG * abs(roll) / M + M * abs(a_y) / (4 * K_TIRE_XY)
    return 2 * (h * abs(a_y) / G + shift) / TRACK


@pytest.fixture(scope="module")
def v3(model: GeneratedModel, tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    return run_scenario(model, "V3", tmp_path_factory.mktemp("V3"))


@pytest.fixture(scope="module")
def built():  # type: ignore[no-untyped-def]
    from soagen.model.parse import load_topology
    from soagen.pipeline import build_checked

    topology = load_topology(TOPOLOGY)
    return topology, build_checked(topology)


def test_v3_step_steer_turns_steadily_as_the_bicycle_model(v3) -> None:  # type: ignore[no-untyped-def]
    """15 m/s, d_ref 0 -> 0.05 rad at 1 s: steady from ~2 s; values over the last 0.5 s.

    Measured: a_y 3.263 m/s^2 against 3.350 by the bicycle model at the model's own
    v = 14.94 m/s and d = 0.05042 rad (-2.6 %: the Magic Formula's curvature at a third
    of the friction puts the slip angles ~5 % above F / (K N)); LTR -0.2844 against
    0.2795 by hand (1.8 %); d 0.8 % above d_ref; the lowest load 1948 N.
    """
    _, table = v3
    t = table["t"]
    last = t >= 3.5
    a_y, v = lateral_acceleration(table)[last].mean(), centre_speed(table)[last].mean()
    delta, ltr = table["delta"][last].mean(), table["LTR"][last].mean()
    roll = table["roll"][last].mean()
    assert np.ptp(lateral_acceleration(table)[last]) < 0.01 * a_y  # steady
    assert abs(a_y / bicycle_ay(v, delta) - 1) < 0.05  # reached 2.6 %
    assert abs(abs(ltr) / quasi_static_ltr(a_y, roll) - 1) < 0.10  # reached 1.8 %
    assert ltr < 0  # a left turn loads the right wheels
    assert abs(delta / 0.05 - 1) < 0.10  # reached 0.8 %
    for w in WHEELS:  # no lift-off
        assert not airborne_intervals(t, table[f"{w}_normal"]), w
    loads = np.concatenate([table[f"{w}_normal"] for w in WHEELS])
    assert -largest(-loads) > 1500  # reached 1948 N


def test_energy_balance_with_the_friction_work(model: GeneratedModel) -> None:
    """E + tire work = E(0) to 1e-7 of E; here its first 0.5 s, the 2 s in the report.

    (report.energy_balance: 15 m/s with a steering and suspension disturbance, no input,
    dampers or rolling resistance; the tires' P_slide + P_deflection from the generated
    tire_slip, integrated over the 1 ms outputs by Simpson's rule.) Measured: over 0.5 s
    2.3e-12 of E = 164.8 kJ with 0.81 J of friction work; over 2 s 1.4e-8 with 41.2 kJ
    (the trapezoidal rule alone would be off by 1.9e-6 of E there).
    """
    balance, friction, quadrature = report.energy_balance(model, 0.5)
    # the friction work is 10x the tolerance at least (0.81 J = 4.9e-6 of E), so a
    # balance that left it out would fail
    assert friction > 10 * 1e-7 * 164790.0
    assert quadrature < 1e-5  # the 1 ms grid resolves the tire power
    assert balance < 1e-7, balance


def test_validate_agrees_with_the_numpy_reference(built) -> None:  # type: ignore[no-untyped-def]
    """The validate check: random consistent states and a short trajectory, slip tires in."""
    from soagen.validate import validate

    topology, model = built
    result = validate(topology, model, states=3, duration=0.02)
    assert result.worst() < 1e-9, result.table(1e-9)  # reached 5.9e-13 (soagen validate, 3 states)


def test_matches_the_numpy_reference_along_v3(model: GeneratedModel, v3, built) -> None:  # type: ignore[no-untyped-def]
    """States of V3 against the numpy KKT solution of soagen.reference, to 1e-9.

    Every 100th output (0.5 s apart: straight, turning in, steady): accelerations,
    contact forces, grasp wrenches, tire_slip (compare_state) and xdot.
    """
    from soagen.reference.numeric import NumericModel
    from soagen.reference.numeric_closure import ClosedChainNumeric
    from soagen.runtime.scenario_file import input_values
    from soagen.validate import Comparison, compare_state, loads_welded_to_carriers

    result, _ = v3
    topology, built_model = built
    tree = NumericModel(loads_welded_to_carriers(topology))
    closed = ClosedChainNumeric(topology)
    scenario = result.scenario
    out, n = Comparison(), model.info["sizes"]["q"]
    for t, x in list(zip(result.trajectory.t, result.trajectory.x, strict=True))[::100]:
        tau = input_values(model, scenario, float(t), x)
        compare_state(built_model, topology, (x[:n], x[n:], tau), tree, closed, out)
        xdot = model.functions["ode"](x, tau, result.p).full().ravel()
        reference = np.concatenate([closed.tree.position_rates(x[:n], x[n:]),
                                    closed.forward_dynamics(x[:n], x[n:], tau)[0]])  # fmt: skip
        out.add("ode xdot", xdot, reference)
    assert out.worst() < 1e-9, out.table(1e-9)  # reached 2.9e-11 (qdd)


def test_v4_fishhook_saturates_the_tires_and_slides_without_lift_off(
    model: GeneratedModel, tmp_path: Path
) -> None:
    """20 m/s fishhook, its first 2.6 s (the second, rightward peak is at 2.3-2.5 s).

    The tires saturate (the front ones first: understeer) at |a_y| = 0.81 g <= mu g; the
    car slides rather than rolls: rolling over needs ~1.36 g (t / 2h), which the tires
    cannot give. Measured: peak |a_y| 7.96 m/s^2 at 2.405 s, peak LTR 0.709 at 2.250 s
    (hand, quasi-static at that a_y and roll: 0.69), no wheel lifts (lowest load 606 N,
    rear right, 2.19 s), roll 0.171 rad, sideslip <= 2.2 deg.
    """
    _, table = run_scenario(model, "V4", tmp_path, duration=2.6)
    t = table["t"]
    a_y = lateral_acceleration(table)
    peak = largest(np.abs(a_y))
    assert 0.75 * G < peak <= 1.05 * MU * G  # reached 7.96 m/s^2 (0.81 g)
    ltr = table["LTR"]
    assert 0.6 < largest(np.abs(ltr)) < 0.8  # reached 0.709
    k = int(np.argmax(np.abs(ltr)))
    assert abs(abs(ltr[k]) / quasi_static_ltr(a_y[k], table["roll"][k]) - 1) < 0.10
    for w in WHEELS:  # no lift-off
        assert not airborne_intervals(t, table[f"{w}_normal"]), w
    assert largest(np.abs(table["roll"])) < 0.25  # reached 0.171 rad: no roll-over
    assert largest(np.abs(report.sideslip(table)[t > 0.1])) < np.radians(5)  # no spin: 2.2 deg
    # the held steering falls 11 % short of d_ref = -0.12 rad: the servo's 2000 N m/rad x
    # error balances the lateral forces at the trail that camber and steer make together
    # (the contact point P' on the rim behind the kingpin, ~ r tan(camber) sin(d))
    held = np.flatnonzero((t > 2.0) & (t < 2.6))[::20]
    names = model.info["names"]
    for i in held:
        q = np.array([table[n][i] for n in names["q"]])
        qd = np.array([table[n][i] for n in names["qd"]])
        tau = np.array([table[n][i] for n in names["tau"]])
        moments = report.kingpin_moments(model, q, qd, tau, model.parameter_defaults)
        servo = 2000 * (table["delta"][i] - (-0.12))  # N m, the spec's servo gain
        assert all(3e-3 < trail < 6e-3 for trail, _ in moments.values())  # reached 3.9-5.0 mm
        tire = sum(m for _, m in moments.values())
        assert 0.9 < tire / servo < 1.4, (t[i], tire, servo)  # reached 1.01-1.34


def test_v2_bumps_keep_every_wheel_on_the_ground(model: GeneratedModel, tmp_path: Path) -> None:
    """V2's first 1.5 s (the whole 5 s in the report run: docs/four_wheel_vehicle.md)."""
    _, table = run_scenario(model, "V2", tmp_path, duration=1.5)
    t = table["t"]
    loads = np.concatenate([table[f"{w}_normal"] for w in WHEELS])
    for w in WHEELS:
        assert not airborne_intervals(t, table[f"{w}_normal"]), w
    assert -largest(-loads) > 1500 and largest(loads) < 5000  # reached 1909-4849 N
    assert largest(np.abs(table["speed"] - 10.0)) < 0.1
    assert largest(np.abs(table["LTR"])) < 1e-4  # straight ahead: no side loads the other


def test_v5_ramp_steer_understeer_gradient_as_the_spec(
    model: GeneratedModel, tmp_path: Path
) -> None:
    """V5's first 5 s (d_ref to 2.5 deg, a_y to 2.8 m/s^2), the linear range.

    K_us is the slope of d - L r / v against a_y / g over 0.5 < a_y < 2.5 m/s^2; the
    spec's linear value is 1/12 - 1/20 = 0.0333 rad/g = 1.91 deg/g; within 15 %.
    Measured: 2.09 deg/g (+9.3 %; the slope grows with a_y, 2.21 deg/g over 1-3.5 m/s^2,
    as the Magic Formula bends). The whole ramp, to the limit a_y, runs outside CI: the
    report script's --scenarios.
    """
    _, table = run_scenario(model, "V5", tmp_path, duration=5.0)
    assert lateral_acceleration(table)[-1] > 2.5
    K = report.understeer_gradient(table, M, A + B, 0.5, 2.5)
    assert abs(K / K_US - 1) < 0.15, np.degrees(K)
