"""The animation's solids and data, without a browser.

Checked against things not derived from them: the inertia of the displayed triangle mesh
(integrated over its tetrahedra, an independent formula) against the topology's mass and
inertia; the frames' poses against the CSV's columns; the contact arrows' world forces
summed over the wheels against the CSV's own world-axes total (contact_total_*).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from soagen.model.expressions import evaluate_float
from soagen.model.parse import load_topology
from soagen.runtime.model import load_model
from soagen.runtime.outputs import default_panels, read_trajectory, write_outputs
from soagen.runtime.scenario import run
from soagen.runtime.scenario_file import load_scenario
from soagen.view.page import POSE, frame_rows, scene_data
from soagen.view.scene import equivalent_box, parameter_values, solids
from tests.checks import assert_close, worst
from tests.conftest import EXAMPLES, GENERATED


def mesh_mass_properties(
    vertices: np.ndarray, triangles: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    """Volume, centroid and second-moment tensor about the centroid of a closed mesh.

    Sum over the tetrahedra (origin, a, b, c) of each outward triangle: volume det/6 and
    integral of x x^T = det/120 (a a^T + b b^T + c c^T + s s^T), s = a + b + c.
    """
    a, b, c = (vertices[triangles[:, i]] for i in range(3))
    det = np.einsum("ij,ij->i", a, np.cross(b, c))
    volume = float(det.sum() / 6.0)
    centroid = (det[:, None] * (a + b + c)).sum(axis=0) / 24.0 / volume
    s = a + b + c
    second = sum(np.einsum("n,ni,nj->ij", det, v, v) for v in (a, b, c, s)) / 120.0
    second = second - volume * np.outer(centroid, centroid)
    return volume, centroid, second


def inertia_of_mesh(
    mass: float, vertices: np.ndarray, triangles: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Centre of mass and inertia about it (kg m^2) of the uniform solid the mesh encloses."""
    volume, centroid, second = mesh_mass_properties(vertices, triangles)
    assert volume > 0, "the mesh is not outward"
    J = mass / volume * second
    return centroid, np.trace(J) * np.eye(3) - J


@pytest.mark.parametrize("example", ["two_arms_box", "two_wheeled_cart", "four_wheel_vehicle"])
def test_boxes_have_the_mass_and_inertia_of_their_body(example: str) -> None:
    topology = load_topology(EXAMPLES / f"{example}.yaml")
    env = parameter_values(topology, {})
    bodies = {link.name: link for arm in topology.arms for link in arm.links}
    bodies |= {f"load{j}": load for j, load in enumerate(topology.loads)}
    boxes = [s for s in solids(topology, env, 1.0) if s.kind == "box"]
    assert boxes
    errors = []
    for solid in boxes:
        body = bodies[solid.body]
        mass = evaluate_float(body.mass, env)
        expected = [[evaluate_float(v, env) for v in row] for row in body.inertia.rows()]
        com, inertia = inertia_of_mesh(mass, solid.vertices, solid.triangles)
        errors.append(assert_close(inertia, expected, 1e-12, f"{solid.body} inertia"))
        com_expected = [evaluate_float(v, env) for v in body.com]
        errors.append(assert_close(com, com_expected, 1e-12, f"{solid.body} com"))
    assert worst(errors) <= 1e-12


def test_a_point_mass_and_a_flat_inertia_get_the_floor() -> None:
    edges, axes = equivalent_box(2.0, np.zeros((3, 3)), 0.05)
    assert np.array_equal(edges, [0.05, 0.05, 0.05])
    assert abs(np.linalg.det(axes) - 1.0) < 1e-12
    # a thin plate: I_z = I_x + I_y, so its thickness is zero and takes the floor
    edges, _ = equivalent_box(1.0, np.diag([1.0, 2.0, 3.0]) / 12.0, 0.01)
    assert sorted(edges.tolist()) == pytest.approx([0.01, 1.0, math.sqrt(2.0)], rel=1e-12)
    edges, _ = equivalent_box(1.0, np.diag([1.0, 2.0, 3.0]) * math.nan, 0.01)
    assert np.array_equal(edges, [0.01, 0.01, 0.01])  # NaN never passes as a size


def test_wheels_are_cylinders_of_the_rolling_radius_about_y() -> None:
    topology = load_topology(EXAMPLES / "four_wheel_vehicle.yaml")
    env = parameter_values(topology, {})
    wheels = [s for s in solids(topology, env, 1.0) if s.kind == "cylinder"]
    assert [w.body for w in wheels] == ["wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr"]
    for wheel in wheels:
        rim = wheel.vertices[:-2]  # the two axle centres last
        assert_close(np.hypot(rim[:, 0], rim[:, 2]), np.full(len(rim), env["r"]), 1e-15)
        volume, centroid, _ = mesh_mass_properties(wheel.vertices, wheel.triangles)
        # the prism's width from the diametral moment: m (3 R^2 + w^2) / 12 = I_diam
        width = math.sqrt(12 * env["I_diam"] / env["m_wheel"] - 3 * env["r"] ** 2)
        assert np.ptp(wheel.vertices[:, 1]) == pytest.approx(width, rel=1e-12)
        assert volume > 0 and float(np.abs(centroid).max()) < 1e-15


def test_frames_are_every_row_within_the_budget_else_every_sth_and_the_last() -> None:
    assert frame_rows(1001) == list(range(1001))
    rows = frame_rows(1001, budget=300)
    assert rows[:3] == [0, 4, 8] and rows[-1] == 1000 and len(rows) == 251
    rows = frame_rows(1002, budget=300)  # 0, 4, ..., 1000 and the last row, 1001
    assert rows[-2:] == [1000, 1001] and len(rows) == 252
    assert frame_rows(0) == [] and frame_rows(1, 1) == [0]


@pytest.fixture(scope="module")
def short_fishhook(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The vehicle's V4 cut to 0.6 s (the steering ramp has begun), run from generated/."""
    out = tmp_path_factory.mktemp("v4")
    text = (EXAMPLES / "scenarios" / "four_wheel_vehicle_V4.yaml").read_text(encoding="utf-8")
    scenario_file = out / "four_wheel_vehicle_V4_short.yaml"
    scenario_file.write_text(text.replace("duration: 4.0", "duration: 0.6"), encoding="utf-8")
    topology = load_topology(EXAMPLES / "four_wheel_vehicle.yaml")
    model = load_model(GENERATED / "four_wheel_vehicle")
    scenario = load_scenario(scenario_file, model, topology)
    write_outputs(run(model, scenario, progress=False), out / "run")
    return out / "run"


def test_page_data_holds_the_csv_poses_and_world_contact_forces(short_fishhook: Path) -> None:
    topology = load_topology(EXAMPLES / "four_wheel_vehicle.yaml")
    data = scene_data(short_fishhook, topology, {}, [])
    header, table, _ = read_trajectory(short_fishhook / "trajectory.csv")
    assert data["rows"] == len(table) == len(data["t"]) == 121
    for body in data["bodies"]:  # verbatim: the page's numbers are the CSV's
        for c, column in zip(POSE, body["pose"], strict=True):
            assert column == table[:, header.index(f"{body['name']}_{c}")].tolist()
    heading = table[:, header.index("wheel_fl_heading")]
    assert float(np.abs(heading).max()) > 1e-3  # the wheels have turned: R_z(heading) matters
    total = sum(np.array(c["force"]) for c in data["contacts"])
    expected = np.array([table[:, header.index(f"contact_total_{c}")] for c in "xyz"])
    assert_close(total, expected, 1e-12, "sum of the arrows' world forces")
    names = load_model(GENERATED / "four_wheel_vehicle").info["names"]
    png = default_panels(header, names["q"], names["qd"], ["load0", "load1"])  # the PNG's
    assert data["panels"] == [{"x": p["x"], "y": p["y"]} for p in png]
    assert png[0]["y"][:5] == ["load0_x", "load0_y", "load0_z", "load0_yaw", "load0_pitch"]
    assert [b["name"] for b in data["bodies"] if b["load"]] == ["load0", "load1"]
    assert [p["label"] for p in png] == ["pose (m, rad)", "speeds qd (rad/s, m/s)",
                                         "contact force (N)", "energy (J)"]  # fmt: skip


def test_the_box_scenario_of_the_docs_squeezes_the_box(tmp_path: Path) -> None:
    """examples/scenarios/two_arms_box_squeeze.yaml, its first 0.05 s: the tips push inward."""
    text = (EXAMPLES / "scenarios" / "two_arms_box_squeeze.yaml").read_text(encoding="utf-8")
    scenario_file = tmp_path / "two_arms_box_squeeze.yaml"
    scenario_file.write_text(text.replace("duration: 2.0", "duration: 0.05"), encoding="utf-8")
    topology = load_topology(EXAMPLES / "two_arms_box.yaml")
    model = load_model(GENERATED / "two_arms_box")
    result = run(model, load_scenario(scenario_file, model, topology), progress=False)
    assert result.incomplete is None
    write_outputs(result, tmp_path / "run")
    header, table, _ = read_trajectory(tmp_path / "run" / "trajectory.csv")
    left, right = (table[-1, header.index(f"grasp{g}_fy")] for g in (0, 1))
    assert left < -1.0 and right > 1.0  # left tip (y > 0) pushes towards -y, right towards +y


def test_the_arrows_scale_ignores_an_indeterminate_force() -> None:
    """A NaN force (a self-stress) neither wins nor hides the largest defined one."""
    import math

    import numpy as np

    from soagen.view.page import largest_force

    nan_first = {"force": np.array([[math.nan, 0.0, 1.0], [3.0, 4.0, 0.0]])}
    plain = {"force": np.array([[0.0, 0.0, 2.0]])}
    assert largest_force([nan_first, plain]) == 5.0
    assert largest_force([plain, nan_first]) == 5.0
    assert largest_force([{"force": np.array([[math.nan, 0.0, 0.0]])}]) == 0.0
    assert largest_force([]) == 0.0
