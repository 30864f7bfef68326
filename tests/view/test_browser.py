"""animation.html in a real browser: headless Chromium (the system's) driven by Playwright.

The page must load with no console error and no network request, hold one frame per CSV
row (or the documented decimation), place every solid where the CSV's pose puts it (read
back from the scene's traces, against scipy's ZYX rotation: 1e-9 m), play, and render a
scene that is not blank. Without a browser these tests are skipped with the reason, except
where SOAGEN_REQUIRE_BROWSER=1 (CI's .ci/run), which turns the skip into a failure.
"""

from __future__ import annotations

import io
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from soagen.cli import main
from soagen.model.parse import load_topology
from soagen.runtime.model import load_model
from soagen.runtime.outputs import read_trajectory, write_outputs
from soagen.runtime.scenario import run
from soagen.runtime.scenario_file import load_scenario
from soagen.view.page import POSE, frame_rows, write_animation
from soagen.view.scene import parameter_values, solids
from tests.checks import worst
from tests.conftest import EXAMPLES, GENERATED

CHROMIUM = os.environ.get("SOAGEN_CHROMIUM", "/usr/bin/chromium")
REQUIRED = os.environ.get("SOAGEN_REQUIRE_BROWSER") == "1"
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
CART = EXAMPLES / "two_wheeled_cart.yaml"
CART_A = EXAMPLES / "scenarios" / "two_wheeled_cart_A.yaml"


def _missing() -> str | None:
    """Why there is no browser to test with, or None."""
    if not Path(CHROMIUM).is_file():
        return f"no Chromium at {CHROMIUM} (apt-get install chromium; .ci/run does)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "the playwright package is not installed (pip install -e '.[test]')"
    return None


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    """A headless Chromium context with a fresh profile that refuses every network request."""
    missing = _missing()
    if missing:
        if REQUIRED:
            pytest.fail(f"SOAGEN_REQUIRE_BROWSER=1 but {missing}")
        pytest.skip(missing)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p, tempfile.TemporaryDirectory(prefix="soagen-chromium-") as profile:
        context = p.chromium.launch_persistent_context(
            profile,
            executable_path=CHROMIUM,
            args=ARGS,
            headless=True,
            viewport={"width": 960, "height": 600},
        )
        context.requests = []  # type: ignore[attr-defined]

        def refuse(route: Any) -> None:
            if not route.request.url.startswith("file:"):
                context.requests.append(route.request.url)  # type: ignore[attr-defined]
                route.abort()
            else:
                route.continue_()

        context.route("**/*", refuse)
        yield context
        context.close()


@pytest.fixture(scope="module")
def cart_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Scenario A of the cart through ``soagen simulate --animate``."""
    out = tmp_path_factory.mktemp("cart") / "run"
    code = main(["simulate", str(CART), "--scenario", str(CART_A), "--out", str(out), "--animate"])
    assert code == 0
    return out


def open_page(context: Any, page_path: Path) -> tuple[Any, list[str]]:
    """The page loaded and ready, and the list its console errors go to."""
    page = context.new_page()
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(f"page error: {e}"))
    page.add_init_script("window.addEventListener('error', e => { window.pageError = e.message; })")
    page.goto(page_path.as_uri())
    page.wait_for_function("window.soagenView !== undefined || window.pageError", timeout=60_000)
    assert page.evaluate("window.pageError || null") is None, errors
    page.evaluate("window.soagenView.ready")
    return page, errors


def displayed(page: Any, frame: int) -> dict[str, np.ndarray]:
    """The scene's traces at ``frame`` (world, m): each body's solid, and the force arrows."""
    page.evaluate(f"window.soagenView.setFrame({frame})")
    shown = page.evaluate(
        """() => {
             const V = window.soagenView, out = {}, xyz = ['x', 'y', 'z'];
             Object.entries(V.ranges).forEach(([name, r]) => {
               const d = V.scene.data[r.trace];
               out[name] = xyz.map(c => d[c].slice(r.first, r.first + r.count)); });
             out.arrows = xyz.map(c => V.scene.data[6][c]);
             out.axes = xyz.map(c => V.scene.data[2][c]);
             [3, 4, 5].forEach((t, m) => { out["grasp" + m] = xyz.map(c => V.scene.data[t][c]); });
             return out; }"""
    )
    return {name: np.array(xyz, dtype=float).T for name, xyz in shown.items()}


def kabsch(local: np.ndarray, world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(p, R) with world = p + R local in the least-squares sense (the displayed pose)."""
    cl, cw = local.mean(axis=0), world.mean(axis=0)
    U, _, Vt = np.linalg.svd((local - cl).T @ (world - cw))
    D = np.diag([1.0, 1.0, float(np.sign(np.linalg.det(Vt.T @ U.T)))])
    R = Vt.T @ D @ U.T
    return cw - R @ cl, R


def pose_errors(
    page: Any, run_dir: Path, frames: list[int], rows: list[int], topology_file: Path = CART
) -> list[float]:
    """Errors (m) of every solid at each frame, R from scipy's ZYX Euler of the CSV's angles.

    Of its displayed vertices against p + R v, and of its displayed pose (fitted to them)
    against the CSV's p and R (times the model's size).
    """
    header, table, _ = read_trajectory(run_dir / "trajectory.csv")
    topology = load_topology(topology_file)
    shown = page.evaluate("Object.keys(window.soagenView.ranges)")
    size = page.evaluate("SOAGEN.size")
    local = {s.body: s.vertices for s in solids(topology, parameter_values(topology, {}), size)}
    assert sorted(shown) == sorted(local) and shown
    errors = []
    for frame, row in zip(frames, rows, strict=True):
        scene = displayed(page, frame)
        for body in shown:
            x, y, z, yaw, pitch, roll = (table[row, header.index(f"{body}_{c}")] for c in POSE)
            R = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
            expected = np.array([x, y, z]) + local[body] @ R.T
            errors.append(float(np.abs(scene[body] - expected).max()))
            p_shown, R_shown = kabsch(local[body], scene[body])
            errors.append(float(np.abs(p_shown - [x, y, z]).max()))
            errors.append(float(np.abs(R_shown - R).max()) * size)
    return errors


def arrow_errors(page: Any, run_dir: Path, frames: list[int]) -> list[float]:
    """Errors (m) of the displayed contact arrows: from the contact point, scale R_z F long."""
    header, table, _ = read_trajectory(run_dir / "trajectory.csv")
    scale = page.evaluate("SOAGEN.force_scale")
    errors = []
    for frame in frames:
        segments = displayed(page, frame)["arrows"].reshape(-1, 3, 3)  # (a, b, gap) each
        for k, arm in enumerate(("left", "right")):
            start, end = segments[3 * k, 0], segments[3 * k, 1]  # each arrow: shaft, 2 barbs
            col = {c: table[frame, header.index(c)] for c in header}
            local = [col[f"{arm}_longitudinal"], col[f"{arm}_lateral"], col[f"{arm}_normal"]]
            local = np.where(np.isfinite(local), local, 0.0)  # NaN (indeterminate) drawn as 0
            heading = col[f"wheel_{arm}_heading"]
            force = Rotation.from_euler("z", heading).apply(local)
            point = [col[f"{arm}_contact_x"], col[f"{arm}_contact_y"], 0.0]
            errors.append(float(np.abs(start - point).max()))
            errors.append(float(np.abs(end - start - scale * force).max()))
    return errors


def joint_axis_errors(page: Any, run_dir: Path, frames: list[int]) -> list[float]:
    """Errors (m) of the displayed joint axes: through the link's origin along R_k a, L long."""
    header, table, _ = read_trajectory(run_dir / "trajectory.csv")
    links = [link for arm in load_topology(CART).arms for link in arm.links]
    axes = [link for link in links if link.joint.kind in ("revolute", "prismatic")]
    assert [link.name for link in axes] == ["hub_left", "hub_right"]
    length = page.evaluate("SOAGEN.axis_length")
    errors = []
    for frame in frames:
        segments = displayed(page, frame)["axes"].reshape(-1, 3, 3)
        for k, link in enumerate(axes):
            pose = [table[frame, header.index(f"{link.name}_{c}")] for c in POSE]
            R = Rotation.from_euler("ZYX", pose[3:]).as_matrix()
            half = 0.5 * length * R @ np.array(link.joint.axis, dtype=float)
            errors.append(float(np.abs(segments[k, 0] - (np.array(pose[:3]) - half)).max()))
            errors.append(float(np.abs(segments[k, 1] - (np.array(pose[:3]) + half)).max()))
    return errors


def grasp_frame_errors(page: Any, run_dir: Path, frames: list[int]) -> list[float]:
    """Errors (m) of the displayed grasp frames: at p_L + R_L r, axes R_L R_g e_i long L."""
    header, table, _ = read_trajectory(run_dir / "trajectory.csv")
    load = load_topology(CART).loads[0]
    length = page.evaluate("SOAGEN.axis_length")
    errors = []
    for frame in frames:
        scene = displayed(page, frame)
        x, y, z, yaw, pitch, roll = (table[frame, header.index(f"load0_{c}")] for c in POSE)
        R_L = Rotation.from_euler("ZYX", [yaw, pitch, roll])
        for g, grasp in enumerate(load.grasps):
            origin = np.array([x, y, z]) + R_L.apply([float(v) for v in grasp.position])
            R = (R_L * Rotation.from_euler("xyz", [float(v) for v in grasp.rpy])).as_matrix()
            for axis in range(3):
                start, end = scene[f"grasp{axis}"].reshape(-1, 3, 3)[g, :2]
                errors.append(float(np.abs(start - origin).max()))
                errors.append(float(np.abs(end - start - length * R[:, axis]).max()))
    return errors


def test_the_cart_page_loads_offline_and_shows_the_csv_poses(browser: Any, cart_run: Path) -> None:
    page_path = cart_run / "animation.html"
    assert page_path.stat().st_size < 20e6
    page, errors = open_page(browser, page_path)
    _, table, _ = read_trajectory(cart_run / "trajectory.csv")
    assert page.evaluate("window.soagenView.frames") == len(table) == 151
    frames = [0, 97, 150]  # the start, a frame after the cart has turned, the end
    assert sorted(page.evaluate("Object.keys(window.soagenView.ranges)")) == [
        "load0", "wheel_left", "wheel_right"]  # fmt: skip
    traces = page.evaluate("Object.fromEntries(Object.entries(window.soagenView.ranges)"
                           ".map(([b, r]) => [b, r.trace]))")  # fmt: skip
    assert traces == {"load0": 1, "wheel_left": 0, "wheel_right": 0}  # loads see-through
    worst_error = worst(pose_errors(page, cart_run, frames, frames))
    assert worst_error <= 1e-9, f"displayed pose off the CSV by {worst_error:.2e} m"
    worst_error = worst(arrow_errors(page, cart_run, frames))
    assert worst_error <= 1e-9, f"contact arrows off the CSV by {worst_error:.2e} m"
    worst_error = worst(joint_axis_errors(page, cart_run, frames))
    assert worst_error <= 1e-9, f"joint axes off the CSV by {worst_error:.2e} m"
    worst_error = worst(grasp_frame_errors(page, cart_run, frames))
    assert worst_error <= 1e-9, f"grasp frames off the CSV by {worst_error:.2e} m"
    assert errors == [] and browser.requests == []
    page.close()


def test_the_page_plays_and_its_scene_is_not_blank(browser: Any, cart_run: Path) -> None:
    from PIL import Image

    page, errors = open_page(browser, cart_run / "animation.html")
    page.evaluate("window.soagenView.setFrame(0)")
    cursor = page.evaluate("document.querySelector('.cursor-line').style.left")
    page.select_option("#speed", "4")
    page.click("#play")
    page.wait_for_function("window.soagenView.frame() > 20", timeout=60_000)
    page.click("#play")  # pause
    assert page.evaluate("document.querySelector('.cursor-line').style.left") != cursor
    clicked = """async () => {  // a click on a panel against t at t = 1.0 s sets that time
        const V = window.soagenView, g = V.plots;
        g.emit('plotly_click', {points: [{x: 1.0, data: g.data[0]}]});
        await V.setFrame(V.frame());
        return V.frame(); }"""
    assert page.evaluate(clicked) == 100
    page.check("#follow")
    page.evaluate("window.soagenView.setFrame(140)")
    pixels = np.asarray(
        Image.open(io.BytesIO(page.locator("#soagen-scene").screenshot())), dtype=float
    )
    assert float(pixels[..., :3].std()) > 10.0, "the 3-D scene rendered blank"
    assert len(np.unique(pixels[..., :3].reshape(-1, 3), axis=0)) > 100
    assert errors == [] and browser.requests == []
    page.close()


def test_a_decimated_page_shows_every_sth_row_and_the_last(
    browser: Any, cart_run: Path, tmp_path: Path
) -> None:
    run_dir = tmp_path / "run"
    shutil.copytree(cart_run, run_dir)
    (run_dir / "animation.html").unlink()
    topology = load_topology(CART)
    write_animation(run_dir, topology, {}, [], frame_budget=50)
    rows = frame_rows(151, 50)
    assert rows[:2] == [0, 4] and rows[-2:] == [148, 150]
    page, errors = open_page(browser, run_dir / "animation.html")
    assert page.evaluate("window.soagenView.frames") == len(rows) == 39
    assert page.evaluate("window.soagenView.frameRows") == rows
    frames = [1, 20, 38]
    worst_error = worst(pose_errors(page, run_dir, frames, [rows[k] for k in frames]))
    assert worst_error <= 1e-9
    assert errors == []
    page.close()


def test_a_tree_without_loads_or_wheels_shows_its_links(browser: Any, tmp_path: Path) -> None:
    """The seven-link arm (no load, no rolling base, no grasp), 0.2 s of its swing."""
    text = (EXAMPLES / "scenarios" / "seven_link_arm_swing.yaml").read_text(encoding="utf-8")
    scenario_file = tmp_path / "seven_link_arm_swing.yaml"
    scenario_file.write_text(text.replace("duration: 1.0", "duration: 0.2"), encoding="utf-8")
    arm = EXAMPLES / "seven_link_arm.yaml"
    model = load_model(GENERATED / "seven_link_arm")
    scenario = load_scenario(scenario_file, model, load_topology(arm))
    write_outputs(run(model, scenario, progress=False), tmp_path / "run")
    write_animation(tmp_path / "run", load_topology(arm), scenario.parameters, scenario.plots)
    page, errors = open_page(browser, tmp_path / "run" / "animation.html")
    assert page.evaluate("window.soagenView.frames") == 21
    worst_error = worst(pose_errors(page, tmp_path / "run", [5, 20], [5, 20], arm))
    assert worst_error <= 1e-9, f"displayed pose off the CSV by {worst_error:.2e} m"
    assert errors == [] and browser.requests == []
    page.close()


def test_soagen_view_writes_the_page_of_a_run_folder_and_keeps_a_users_files(
    cart_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run_dir = tmp_path / "run"
    shutil.copytree(cart_run, run_dir)
    model = GENERATED / "two_wheeled_cart"
    args = ["view", str(run_dir), str(CART), "--scenario", str(CART_A), "--model", str(model)]
    assert main(args) == 2  # animation.html is there: replaced only with --force
    assert "exists (give --force" in capsys.readouterr().err
    before = (run_dir / "animation.html").read_bytes()
    assert main([*args, "--force"]) == 0
    assert (run_dir / "animation.html").read_bytes() == before  # deterministic bytes
    cart_b = EXAMPLES / "scenarios" / "two_wheeled_cart_B.yaml"
    assert main(["view", str(run_dir), str(CART), "--scenario", str(cart_b), "--force"]) == 2
    assert "is a run of the scenario two_wheeled_cart_A.yaml" in capsys.readouterr().err
    other = EXAMPLES / "seven_link_arm.yaml"
    assert main(["view", str(run_dir), str(other), "--scenario", str(CART_A), "--force"]) == 2
    (tmp_path / "mine").mkdir()
    assert main(["view", str(tmp_path / "mine"), str(CART), "--scenario", str(CART_A)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and "is not a run folder" in err[1], err
    assert list((tmp_path / "mine").iterdir()) == []


def test_soagen_view_of_a_run_folder_alone_finds_its_files_through_run_json(
    cart_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """run.json records the topology and scenario relative to the run folder."""
    before = (cart_run / "animation.html").read_bytes()
    model = str(GENERATED / "two_wheeled_cart")
    assert main(["view", str(cart_run), "--model", model, "--force"]) == 0
    assert (cart_run / "animation.html").read_bytes() == before
    moved = tmp_path / "elsewhere" / "deeper" / "run"  # the relative paths no longer lead there
    shutil.copytree(cart_run, moved)
    capsys.readouterr()
    assert main(["view", str(moved), "--model", model, "--force"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "(from run.json) is gone: give TOPOLOGY" in err[0], err
    assert main(["view", str(moved), str(CART), "--model", model, "--force"]) == 2
    assert "give --scenario S.yaml" in capsys.readouterr().err
    assert main(["view", str(moved), str(CART), "--scenario", str(CART_A), "--model", model,
                 "--force"]) == 0  # fmt: skip
    assert (moved / "animation.html").read_bytes() == before
