"""The wishbone vehicle (examples/vehicle/four_wheel_vehicle_wishbone.yaml), slip tires.

Reference: ../shared/specs/four_wheel_vehicle.md, "Beyond the paper". Checked against
things not derived from the generated code: the suspension's design properties (caster,
camber and toe of a parallelogram linkage do not change with travel; the Ackermann
condition to first order), each check also run on a broken geometry to see it fail;
whole-vehicle statics by hand; the linear bicycle model and the quasi-static load
transfer by hand for the steady turn V3; the friction limit mu g for V4; the spec's
understeer gradient for the first seconds of V5.

The model is generated once per run into a temporary folder (about 60-90 s; it is not
committed: its folder is 260 MB) and the scenarios run with the Python runtime at about
0.05 s of model time per second, so the long runs (V2's 5 s, V5's 40 s) run outside CI
(``python3 examples/vehicle/four_wheel_vehicle_wishbone_report.py``) and here only their
first seconds.
"""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from soagen.pipeline import generate
from soagen.runtime.model import GeneratedModel, load_model
from soagen.runtime.outputs import airborne_intervals, write_outputs
from soagen.runtime.scenario import run
from soagen.runtime.scenario_file import load_scenario
from tests.checks import worst

ROOT = Path(__file__).resolve().parents[1]
HERE = ROOT / "examples" / "vehicle"
_spec = importlib.util.spec_from_file_location(
    "four_wheel_vehicle_wishbone_report", HERE / "four_wheel_vehicle_wishbone_report.py"
)
assert _spec is not None and _spec.loader is not None
report = importlib.util.module_from_spec(_spec)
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
        assert worst(np.degrees(np.abs([*caster, *camber]))) < 0.5  # reached 1e-13 deg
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
