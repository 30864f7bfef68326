"""``animation.html``: one self-contained page that plays a run folder in 3-D.

The page holds plotly.js (inlined from the pinned ``plotly`` package: no network at view
time), the scene (each body's solid in its own frame, joint axes, grasp frames, the
ground or terrain), the frames' poses taken verbatim from ``trajectory.csv`` (every number
round-trip exact), the contact-force arrows and the scenario's plot panels. The player
(``player.js``) places every solid at a frame as p + R(yaw, pitch, roll) v, R =
Rz Ry Rx (the CSV's ZYX angles), and moves the panels' time cursor with it.

Frames: every CSV row while there are at most ``FRAME_BUDGET``; beyond that every s-th
row, s = ceil(rows / FRAME_BUDGET), and always the last row. The plot panels hold the
same rows, so that the page's size is bounded whatever the run's length.
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from soagen.folders import replaced_at_the_end
from soagen.model.expressions import evaluate_float
from soagen.model.topology import Topology, load_body
from soagen.runtime.outputs import default_panels, read_trajectory
from soagen.view.scene import grasp_frames, joint_axes, parameter_values, solids

FRAME_BUDGET = 2500
"""Most frames a page holds (V2 of the vehicle has 1001 rows: all of them)."""

FORCE_FRACTION = 0.35
"""The largest contact force of the run is drawn this fraction of the model's size long."""

AXIS_FRACTION = 0.12
"""Joint axes and grasp frames are drawn this fraction of the model's size long."""

TERRAIN_POINTS = 160
"""Grid points of the terrain surface along its longer side."""

POSE = ("x", "y", "z", "yaw", "pitch", "roll")


class AnimationError(ValueError):
    """A run folder the page cannot be made from: one line, with the fix."""


def plotly_version() -> str:
    """The versions of the Python package plotly and of the plotly.js it ships (inlined)."""
    import re

    import plotly
    from plotly.offline import get_plotlyjs

    js = re.search(r"plotly\.js v([0-9][^\s*]*)", get_plotlyjs()[:200])
    return f"plotly.js {js.group(1) if js else '(unknown)'} of plotly {plotly.__version__}"


def frame_rows(n_rows: int, budget: int = FRAME_BUDGET) -> list[int]:
    """The CSV rows shown as frames: all up to ``budget``, else every s-th and the last."""
    if n_rows <= 0:
        return []
    stride = max(1, math.ceil(n_rows / budget))
    rows = list(range(0, n_rows, stride))
    if rows[-1] != n_rows - 1:
        rows.append(n_rows - 1)
    return rows


def _column(header: list[str], table: np.ndarray, name: str, where: Path) -> np.ndarray:
    if name not in header:
        raise AnimationError(
            f"{where}: no column {name!r} (the CSV is not a run of this topology: give the "
            "topology the run was made from)"
        )
    return table[:, header.index(name)]


def body_names(topology: Topology) -> list[str]:
    """The posed bodies as the CSV names them: links arm by arm, then load0, load1, ..."""
    links = [link.name for arm in topology.arms for link in arm.links]
    return [*links, *load_names(topology)]


def load_names(topology: Topology) -> list[str]:
    """The loads as the CSV names them: load0, load1, ..."""
    return [load_body(j) for j in range(len(topology.loads))]


def model_size(origins: np.ndarray, topology: Topology, env: Mapping[str, float]) -> float:
    """A length scale of the model (m): the diagonal of its bodies' origins at the start."""
    finite = origins[np.all(np.isfinite(origins), axis=1)]
    diagonal = float(np.linalg.norm(np.ptp(finite, axis=0))) if len(finite) else 0.0
    radii = [evaluate_float(a.rolling.radius, env) for a in topology.arms if a.rolling]
    return max(diagonal, 4.0 * max(radii, default=0.0), 0.1)


def _contacts(
    topology: Topology, header: list[str], table: np.ndarray, env: Mapping[str, float], where: Path
) -> list[dict[str, Any]]:
    """Each rolling contact's point (ground + terrain under it) and force (world, N) per row.

    The CSV gives [longitudinal, lateral, normal] in the wheel's heading frame Rz(heading)
    (runtime.columns); an indeterminate (NaN) component is drawn as 0.
    """
    out = []
    for arm in topology.arms:
        if arm.rolling is None or f"{arm.name}_normal" not in header:
            continue
        wheel = arm.links[arm.rolling.wheel].joint.name
        heading = _column(header, table, f"{wheel}_heading", where)
        x = _column(header, table, f"{arm.name}_contact_x", where)
        y = _column(header, table, f"{arm.name}_contact_y", where)
        local = np.column_stack(
            [_column(header, table, f"{arm.name}_{c}", where)
             for c in ("longitudinal", "lateral", "normal")]
        )  # fmt: skip
        local = np.where(np.isfinite(local), local, 0.0)
        c, s = np.cos(heading), np.sin(heading)
        force = np.column_stack([c * local[:, 0] - s * local[:, 1],
                                 s * local[:, 0] + c * local[:, 1], local[:, 2]])  # fmt: skip
        z = np.array([ground_height(arm.rolling, env, a, b) for a, b in zip(x, y, strict=True)])
        out.append({"arm": arm.name, "point": np.column_stack([x, y, z]), "force": force})
    return out


def ground_height(rolling: Any, env: Mapping[str, float], x: float, y: float) -> float:
    """The ground's height (m) at (x, y): the plane plus the terrain h(x, y), if any."""
    height = evaluate_float(rolling.ground, env)
    if rolling.terrain is not None and math.isfinite(x) and math.isfinite(y):
        height += evaluate_float(rolling.terrain, {**env, "x": float(x), "y": float(y)})
    return height


def _ground(
    topology: Topology, env: Mapping[str, float], origins: np.ndarray, size: float
) -> dict[str, Any]:
    """The ground surface: the terrain of the first rolling base (or its plane), else z = 0.

    It spans the bodies' origins over the whole run, with a margin of half the model's size.
    Without rolling bases it is the plane z = min(0, the lowest origin), for reference.
    """
    finite = origins[np.all(np.isfinite(origins), axis=1)]
    lo, hi = finite.min(axis=0) - 0.5 * size, finite.max(axis=0) + 0.5 * size
    rolling = next((a.rolling for a in topology.arms if a.rolling is not None), None)
    if rolling is None or rolling.terrain is None:
        z = (
            evaluate_float(rolling.ground, env)
            if rolling is not None
            else min(0.0, float(finite[:, 2].min()))
        )
        return {"x": [float(lo[0]), float(hi[0])], "y": [float(lo[1]), float(hi[1])],
                "z": [[z, z], [z, z]], "label": "ground"}  # fmt: skip
    longer = max(hi[0] - lo[0], hi[1] - lo[1])
    nx = max(2, round(TERRAIN_POINTS * (hi[0] - lo[0]) / longer))
    ny = max(2, round(TERRAIN_POINTS * (hi[1] - lo[1]) / longer))
    xs, ys = np.linspace(lo[0], hi[0], nx), np.linspace(lo[1], hi[1], ny)
    grid = [[ground_height(rolling, env, float(x), float(y)) for x in xs] for y in ys]
    return {"x": xs.tolist(), "y": ys.tolist(), "z": grid, "label": "terrain"}


def _numbers(values: Sequence[float] | np.ndarray) -> list[float | None]:
    """Floats for the page, round-trip exact; a non-finite value becomes null (a gap)."""
    return [float(v) if math.isfinite(v) else None for v in np.asarray(values, float).tolist()]


def scene_data(
    run_dir: Path,
    topology: Topology,
    overrides: Mapping[str, float],
    plots: list[dict[str, Any]],
    frame_budget: int = FRAME_BUDGET,
) -> dict[str, Any]:
    """Everything the page shows, as plain data (the page's ``SOAGEN`` object)."""
    csv_path = run_dir / "trajectory.csv"
    header, table, incomplete = read_trajectory(csv_path)
    if not len(table):
        raise AnimationError(f"{csv_path}: has no rows (run the scenario again)")
    env = parameter_values(topology, overrides)
    rows = frame_rows(len(table), frame_budget)
    frames = table[rows]
    bodies = body_names(topology)
    poses = {b: np.column_stack([_column(header, frames, f"{b}_{c}", csv_path) for c in POSE])
             for b in bodies}  # fmt: skip
    origins = np.vstack([p[:, :3] for p in poses.values()])
    size = model_size(np.array([p[0, :3] for p in poses.values()]), topology, env)
    contacts = _contacts(topology, header, frames, env, csv_path)
    peak = largest_force(contacts)
    shown = {s.body: s for s in solids(topology, env, size)}
    axes = joint_axes(topology)
    grasps = grasp_frames(topology, env)
    drawn = sorted({*shown, *(a.body for a in axes), *(g.body for g in grasps)}, key=bodies.index)
    arm_of = {link.name: k for k, arm in enumerate(topology.arms) for link in arm.links}
    qd = [f"{n}_d" for n in topology.state_names]
    loads = load_names(topology)
    panels = plots or default_panels(header, topology.position_names, qd, loads)
    used = sorted({c for p in panels for c in [p["x"], *p["y"]]} | {"t"}, key=header.index)
    return {
        "model": topology.name,
        "description": topology.description,
        "incomplete": incomplete,
        "rows": len(table),
        "frame_rows": rows,
        "t": _numbers(frames[:, 0]),
        "size": size,
        "bodies": [
            {
                "name": b,
                "load": b in loads,
                "arm": arm_of.get(b, -1),
                "pose": [_numbers(frames_col) for frames_col in poses[b].T],
                **(
                    {
                        "label": shown[b].label,
                        "kind": shown[b].kind,
                        "vertices": shown[b].vertices.tolist(),
                        "triangles": shown[b].triangles.tolist(),
                    }
                    if b in shown
                    else {}
                ),
            }
            for b in drawn
        ],
        "axes": [
            {"body": a.body, "joint": a.joint, "kind": a.kind, "axis": list(a.axis)} for a in axes
        ],
        "grasps": [
            {
                "body": g.body,
                "arm": g.arm,
                "kind": g.kind,
                "position": list(g.position),
                "rotation": [list(r) for r in g.rotation],
            }
            for g in grasps
        ],
        "axis_length": AXIS_FRACTION * size,
        "contacts": [
            {
                "arm": c["arm"],
                "point": [_numbers(v) for v in c["point"].T],
                "force": [_numbers(v) for v in c["force"].T],
            }
            for c in contacts
        ],
        "force_scale": FORCE_FRACTION * size / peak if peak > 0 else 0.0,
        "bounds": [_numbers(np.nanmin(origins, axis=0)), _numbers(np.nanmax(origins, axis=0))],
        "ground": _ground(topology, env, origins, size),
        "panels": [{"x": p["x"], "y": list(p["y"])} for p in panels],
        "columns": {c: _numbers(frames[:, header.index(c)]) for c in used},
    }


def render_page(data: Mapping[str, Any], scenario_name: str) -> str:
    """The page's text: plotly.js, the data and the player, inlined (no network)."""
    from plotly.offline import get_plotlyjs

    player = resources.files("soagen.view").joinpath("player.js").read_text(encoding="utf-8")
    payload = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
    payload = payload.replace("</", "<\\/")  # never closes the script element
    title = f"soagen: {data['model']}, {scenario_name}"
    return "\n".join(
        [
            "<!DOCTYPE html>",
            '<html lang="en"><head><meta charset="utf-8">',
            f"<title>{_escape(title)}</title>",
            f"<!-- soagen animation; {plotly_version()} inlined (MIT licence) -->",
            f"<style>{PAGE_STYLE}</style>",
            f"<script>{get_plotlyjs()}</script>",
            "</head><body>",
            f'<div id="bar"><b>{_escape(title)}</b> <span id="note"></span><br>'
            '<button id="play">play</button> '
            '<input id="slider" type="range" min="0" value="0" step="1"> '
            '<span id="time"></span> speed <select id="speed">'
            + "".join(
                f'<option value="{s}"{" selected" if s == 1 else ""}>{s}x</option>'
                for s in (0.1, 0.25, 0.5, 1, 2, 4)
            )
            + '</select> <label><input id="follow" type="checkbox"> follow camera</label>'
            ' <span id="legend"></span></div>',
            '<div id="main"><div id="soagen-scene"></div><div id="soagen-plots"></div></div>',
            f"<script>const SOAGEN = {payload};\nSOAGEN.scenario = {_js_string(scenario_name)};",
            "</script>",
            f"<script>{player}</script>",
            "</body></html>",
            "",
        ]
    )


PAGE_STYLE = (
    "body{margin:0;font:13px sans-serif}#bar{padding:6px 10px;background:#f3f3f3}"
    "#slider{width:40%;vertical-align:middle}#main{display:flex;height:calc(100vh - 60px)}"
    "#soagen-scene{flex:3;min-width:0}#soagen-plots{flex:2;min-width:0;overflow-y:auto}"
    "#note{color:#b00}"
)


def _escape(text: str) -> str:
    """Text for HTML (element content and attribute values)."""
    return html.escape(text, quote=True)


def _js_string(text: str) -> str:
    """A JavaScript string literal of ``text`` that cannot close the script element."""
    return json.dumps(text).replace("</", "<\\/")


def write_animation(
    run_dir: str | Path,
    topology: Topology,
    overrides: Mapping[str, float],
    plots: list[dict[str, Any]],
    frame_budget: int = FRAME_BUDGET,
) -> Path:
    """Write ``run_dir/animation.html`` from the run's CSV and run.json (atomically).

    ``topology`` is the run's model (its name must be run.json's ``model``), ``overrides``
    the scenario's parameter values, ``plots`` its panels (empty: the PNG's defaults).
    """
    run_dir = Path(run_dir)
    info = check_run(run_dir, topology)
    data = scene_data(run_dir, topology, overrides, plots, frame_budget)
    path = run_dir / "animation.html"
    with replaced_at_the_end(path) as tmp:
        tmp.write_text(render_page(data, str(info["scenario"])), encoding="utf-8")
    return path


def check_run(run_dir: Path, topology: Topology) -> dict[str, Any]:
    """run.json of a run folder of ``topology``'s model, or :class:`AnimationError`."""
    info = read_run_signature(run_dir)
    if info["model"] != topology.name:
        raise AnimationError(
            f"{run_dir}: is a run of {info['model']!r}, not of {topology.name!r} (give the "
            "topology the run was made from)"
        )
    return info


def run_sources(run_dir: Path, topology: str | None, scenario: str | None) -> tuple[str, str]:
    """The topology and scenario files of a run: as given, else where run.json records them.

    run.json holds them relative to the run folder (soagen simulate writes them); a
    recorded file that is gone is :class:`AnimationError` with the fix.
    """
    info = read_run_signature(run_dir)
    found = []
    for given, key, what in ((topology, "topology_file", "TOPOLOGY"),
                             (scenario, "scenario_file", "--scenario S.yaml")):  # fmt: skip
        if given is not None:
            found.append(given)
            continue
        recorded = info.get(key)
        path = run_dir / recorded if isinstance(recorded, str) else None
        if path is None or not path.is_file():
            where = f"{recorded} (from run.json) is gone" if path else "run.json names none"
            raise AnimationError(f"{run_dir}: {where}: give {what} of the run")
        found.append(str(path))
    return found[0], found[1]


def largest_force(contacts: list[dict[str, Any]]) -> float:
    """The largest contact force of the run (N) that is defined; 0 for none.

    An indeterminate (NaN) force is left out here, as it is drawn as 0: the arrows' scale
    must not become NaN (Python's max would keep or drop a NaN by its place).
    """
    norms = np.concatenate([np.linalg.norm(c["force"], axis=1) for c in contacts] or [[]])
    finite = norms[np.isfinite(norms)]
    return float(finite.max()) if finite.size else 0.0


def read_run_signature(run_dir: Path) -> dict[str, Any]:
    """run.json of a run folder, or :class:`AnimationError` if it is not one."""
    try:
        info = json.loads((run_dir / "run.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        info = None
    if not isinstance(info, dict) or not {"model", "scenario"} <= set(info):
        raise AnimationError(
            f"{run_dir}: is not a run folder (no run.json of soagen simulate; give the --out "
            "folder of a run)"
        )
    if not (run_dir / "trajectory.csv").is_file():
        raise AnimationError(f"{run_dir}: has no trajectory.csv (run the scenario again)")
    return info
