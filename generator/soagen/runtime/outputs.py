"""What a run leaves: trajectory.csv, its plot, the report and the events (lift-offs).

The CSV's rows are the scenario's output times, every number round-trip exact; a run that
ended early is marked (``# incomplete: <reason>``) and written up to where it ended.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from soagen import __version__
from soagen.folders import replaced_at_the_end
from soagen.runtime.columns import bodies, load_bodies, output_columns, output_row
from soagen.runtime.integrate import IntegrationStop
from soagen.runtime.scenario import Run
from soagen.runtime.scenario_file import evaluate_expression, input_values, one_line


def write_outputs(
    run_: Run, out_dir: Path, reraise_interrupt: bool = True, topology_file: str | None = None
) -> tuple[Path, Path | None]:
    """``trajectory.csv`` with named columns (and ``trajectory.png`` when matplotlib is there).

    Columns: t, q, qd, qdd, inputs, the world pose of every link and load (origin, ZYX
    angles), energies, grasp wrenches, pseudo-joint torques, contact forces, the model's
    derived outputs, then the scenario's; NaN marks an indeterminate force. Rows are the
    scenario's output times (the integrator's continuous extension, the end of the run
    always the last row), every number written round-trip exact (``repr``). A run that
    ended early is written up to where it ended, the CSV's first line is
    ``# incomplete: <reason>`` and the plot's title says so. A run ended by Ctrl-C is
    written without its plot (the CSV holds it all, and drawing would delay the stop),
    then KeyboardInterrupt is raised again (``reraise_interrupt``), so that the command
    ends as interrupted (exit 130) with what was computed on disk.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    header, table = trajectory_table(run_)
    csv_path = out_dir / "trajectory.csv"
    with replaced_at_the_end(csv_path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as fh:
        if run_.incomplete:
            fh.write(f"# incomplete: {one_line(run_.incomplete)}\n")
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows([[repr(v) for v in row.tolist()] for row in table])
    panels = run_.scenario.plots
    title = f"INCOMPLETE: {run_.incomplete}" if run_.incomplete else None
    # no plot after Ctrl-C: drawing it takes seconds on a loaded machine, the stop must not
    png = None
    if not run_.interrupted:
        png_path, loads = out_dir / "trajectory.png", load_bodies(run_.model)
        png = _plot(table, header, run_.model.info, png_path, loads, panels, title)
    write_run_signature(run_, out_dir, [csv_path, *([png] if png else [])], topology_file)
    if run_.interrupted and reraise_interrupt:
        print(f"soagen simulate: {run_.incomplete}; wrote {csv_path} up to there (marked "
              "incomplete)", file=sys.stderr, flush=True)  # fmt: skip
        raise KeyboardInterrupt
    return csv_path, png


def trajectory_table(run_: Run) -> tuple[list[str], np.ndarray]:
    """The run's columns as (header, rows): what ``trajectory.csv`` holds (see write_outputs).

    The model's columns at the output times with yaw and roll unwrapped (continuous
    Euler angles), then the scenario's outputs computed from those (NaN where undefined).
    """
    traj = run_.trajectory
    header = ["t", *output_columns(run_.model)]
    rows = []
    for t, x in zip(traj.t_out, traj.x_out, strict=True):
        try:
            u = input_values(run_.model, run_.scenario, float(t), x).tolist()
        except IntegrationStop:  # the input failing where the run ended
            u = [math.nan] * len(run_.model.info["names"]["tau"])
        rows.append([float(t), *output_row(run_.model, x, u, run_.p)])
    table = np.array(rows, dtype=float).reshape(len(rows), len(header))
    angles = {f"{b}_{a}" for b in bodies(run_.model) for a in ("yaw", "roll")}
    for k, name in enumerate(header):
        if name in angles and len(table):
            finite = np.isfinite(table[:, k])
            table[finite, k] = np.unwrap(table[finite, k])
    derived = []
    for row in table:  # the scenario's columns, from the unwrapped ones
        values = dict(zip(header, row.tolist(), strict=True))
        for name, expr in run_.scenario.outputs.items():
            values[name] = derived_value(expr, values)
        derived.append([values[name] for name in run_.scenario.outputs])
    header += list(run_.scenario.outputs)
    return header, np.column_stack([table, np.array(derived).reshape(len(table), -1)])


def read_trajectory(csv_path: str | Path) -> tuple[list[str], np.ndarray, str | None]:
    """(header, rows, incomplete reason or None) of a ``trajectory.csv``."""
    with open(csv_path, encoding="utf-8") as fh:
        lines = fh.read().splitlines()
    reason = None
    if lines and lines[0].startswith("# incomplete: "):
        reason = lines.pop(0).removeprefix("# incomplete: ")
    header = lines[0].split(",") if lines else []
    rows = np.array([[float(v) for v in line.split(",")] for line in lines[1:] if line],
                    dtype=float).reshape(-1, len(header))  # fmt: skip
    return header, rows, reason


def default_panels(
    header: Sequence[str], q: Sequence[str], qd: Sequence[str], loads: Sequence[str]
) -> list[dict[str, Any]]:
    """The default panels of a run's plot: poses of the loads (or q), speeds, forces, energy.

    Each ``{"x": "t", "y": columns, "label": axis label}``; a panel without columns in
    ``header`` is left out. ``q`` and ``qd`` are the model's names (model.json ``names``),
    ``loads`` the loads' body names (load0, ...). The PNG of ``soagen simulate`` and the
    animation page (soagen.view) both use them.
    """
    present = set(header)
    pose = [f"{b}_{c}" for b in loads for c in ("x", "y", "z", "yaw", "pitch")]
    pose = [c for c in pose if c in present]
    contact = [h for h in header if h.endswith(("_normal", "_longitudinal", "_lateral"))]
    grasp = [h for h in header if h.startswith("grasp") and h[-2:] in ("fx", "fy", "fz")]
    panels = [
        (pose or [n for n in q if n in present], "pose (m, rad)"),
        ([n for n in qd if n in present], "speeds qd (rad/s, m/s)"),
        (contact or grasp, "contact force (N)" if contact else "grasp force (N)"),
        ([e for e in ("E_kin", "E_pot", "E_total") if e in present], "energy (J)"),
    ]
    return [{"x": "t", "y": cols, "label": label} for cols, label in panels if cols]


def _plot(
    rows: np.ndarray,
    header: list[str],
    info: Mapping[str, Any],
    path: Path,
    loads: Sequence[str],
    chosen: list[dict[str, Any]] | None = None,
    title: str | None = None,
) -> Path | None:
    """The ``chosen`` panels, or pose (loads, or q), speeds, forces and energy against t."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    layout = default_panels(header, info["names"]["q"], info["names"]["qd"], loads)
    if chosen:
        layout = [{**panel, "label": ", ".join(panel["y"])} for panel in chosen]
    against_t = all(panel["x"] == "t" for panel in layout)
    fig, axes = plt.subplots(
        len(layout), 1, figsize=(8, 2.6 * len(layout)), sharex=against_t, squeeze=False
    )
    for ax, panel in zip(axes[:, 0], layout, strict=True):
        x = rows[:, header.index(panel["x"])]
        for name in panel["y"]:
            ax.plot(x, rows[:, header.index(name)], label=name)
        ax.set_ylabel(panel["label"])
        if panel["x"] != "t":
            ax.set_xlabel(panel["x"])
            ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6, ncol=4, loc="upper right")
    if against_t or layout[-1]["x"] == "t":
        axes[-1, 0].set_xlabel("t (s)")
    if title:
        fig.suptitle(title if len(title) <= 110 else title[:107] + "...", color="red",
                     fontsize=8)  # fmt: skip
    fig.tight_layout()
    with replaced_at_the_end(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)
    return path


def describe(run_: Run, paths: Mapping[str, Path | None]) -> str:
    """One-paragraph summary of a run for the terminal."""
    traj = run_.trajectory
    n = len(run_.model.info["names"]["q"])
    kin, pot = (float(v) for v in run_.model.functions["energy"](traj.x[0, :n], traj.x[0, n:],
                                                                  run_.p))  # fmt: skip
    lines = [
        f"{run_.model.info['name']}: {run_.scenario.duration} s in {len(traj.t) - 1} steps "
        f"(rtol {run_.scenario.rtol:g}); initial energy {kin + pot:.6g} J",
        f"initial state moved by {run_.moved_by:.2e} to satisfy the closure"
        if "closure" in run_.model.functions
        else "tree: no closure to satisfy",
    ]
    if run_.incomplete:
        lines.append(f"INCOMPLETE: {run_.incomplete}")
    elif traj.stopped and run_.scenario.stop is not None:
        lines.append(f"stopped at t = {traj.t[-1]:.4f} s: {run_.scenario.stop[0]} > 0")
    csv_path = paths.get("csv")
    if csv_path is not None:
        derived = [*run_.model.info["names"].get("outputs", []), *run_.scenario.outputs]
        lines += events(Path(csv_path), derived)
    lines += [f"wrote {p}" for p in paths.values() if p is not None]
    return "\n".join(lines)


AIRBORNE = 1e-6
"""A normal force below this (N) is zero: off the ground (the solve leaves ~1e-11 N)."""


def airborne_intervals(t: np.ndarray, normal: np.ndarray) -> list[tuple[float, float]]:
    """The time intervals (s) in which a wheel's normal force is zero (off the ground)."""
    off = np.asarray(normal) <= AIRBORNE
    out, k = [], 0
    while k < len(t):
        if not off[k]:
            k += 1
            continue
        j = k
        while j + 1 < len(t) and off[j + 1]:
            j += 1
        out.append((float(t[k]), float(t[min(j + 1, len(t) - 1)])))  # back on at j + 1
        k = j + 1
    return out


def events(csv_path: Path, derived: list[str]) -> list[str]:
    """Summary lines from a run's CSV: wheel lift-offs and the range of derived outputs."""
    header, table, _ = read_trajectory(csv_path)
    t, lines = table[:, 0], []
    for k, name in enumerate(header):
        if name.endswith("_normal"):
            spans = airborne_intervals(t, table[:, k])
            if spans:
                listed = ", ".join(f"{a:.3f}-{b:.3f} s" for a, b in spans)
                lines.append(f"wheel {name.removesuffix('_normal')} off the ground: {listed}")
    for name in derived:
        col = table[:, header.index(name)]
        if np.all(np.isnan(col)):
            lines.append(f"{name}: undefined (NaN) throughout")
            continue
        k_max, k_min = int(np.nanargmax(col)), int(np.nanargmin(col))
        lines.append(
            f"{name}: min {col[k_min]:.4g} at {t[k_min]:.3f} s, max {col[k_max]:.4g} at "
            f"{t[k_max]:.3f} s"
        )
    return lines


def derived_value(expr: Any, values: Mapping[str, float]) -> float:
    """A derived column's value; NaN where it has none (e.g. a division by zero)."""
    try:
        return evaluate_expression(expr, values)
    except (ArithmeticError, ValueError):
        return math.nan


def write_run_signature(
    run_: Run, out_dir: Path, files: list[Path], topology_file: str | None = None
) -> None:
    """``run.json``: what the folder holds, by which soagen (the run folder's signature).

    ``soagen simulate --force`` replaces a folder only if it carries this signature and
    nothing but the files listed (soagen.folders.RUN_FOLDER). With ``topology_file``, the
    topology and scenario files are recorded relative to the folder (``soagen view RUN_DIR``
    finds them). No times, no absolute paths: the same run gives the same bytes.
    """
    info: dict[str, object] = {
        "soagen_version": __version__,
        "model": run_.model.info["name"],
        "scenario": Path(run_.scenario.file).name,
        "incomplete": run_.incomplete,
        "files": sorted(path.name for path in files),
    }
    if topology_file is not None:  # out_dir is a sibling of the final folder: same relpath
        here = out_dir.resolve()
        info["topology_file"] = os.path.relpath(Path(topology_file).resolve(), here)
        info["scenario_file"] = os.path.relpath(Path(run_.scenario.file).resolve(), here)
    text = json.dumps(info, indent=2, sort_keys=True) + "\n"
    (out_dir / "run.json").write_text(text, encoding="utf-8")
