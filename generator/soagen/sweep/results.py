"""A sweep's folder: its signature, the journal of finished cases, the table, summary, plots.

``sweep.json`` marks the folder as soagen's (soagen.folders: a folder holding anything
else is never written). ``journal.jsonl`` gets one line per finished case as batches come
back (written whole with signals held), so an interrupted sweep keeps every finished case
and ``--resume`` finds them by key. ``results.csv`` (one row per case, in case order,
every number round-trip exact), ``summary.md``, the heat maps ``<study>_<metric>.png`` and
the trajectories ``<study>_case_<index>.csv`` are each written to a temporary name and
renamed: never half-written.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from soagen import __version__
from soagen.folders import OutputKind, replaced_at_the_end, signals_deferred
from soagen.sweep.case_run import STATUS
from soagen.sweep.study import Plot, Study

SWEEP_FOLDER = OutputKind(
    "soagen sweep",
    "sweep.json",
    ("soagen_version", "study", "scenario", "model"),
    "study",
    frozenset({"sweep.json", "journal.jsonl", "results.csv", "summary.md"}),
    (".csv", ".png"),
)
"""A sweep folder of ``soagen sweep`` (its own files: see the module docstring)."""


def write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` whole (a temporary file renamed)."""
    with replaced_at_the_end(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_signature(out: Path, study: Study, scenario: str, model: str) -> None:
    """``sweep.json``: whose folder this is (no times: the same sweep gives the same bytes)."""
    info = {
        "soagen_version": __version__,
        "study": study.name,
        "study_file": Path(study.file).name,
        "scenario": Path(scenario).name,
        "model": model,
    }
    write_text(out / "sweep.json", json.dumps(info, indent=2, sort_keys=True) + "\n")


def read_journal(out: Path) -> dict[str, dict[str, Any]]:
    """Finished rows by case key (a torn last line, from a killed process, is skipped)."""
    path = out / "journal.jsonl"
    rows: dict[str, dict[str, Any]] = {}
    if not path.exists():
        return rows
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if isinstance(row, dict) and isinstance(row.get("key"), str):
            rows[row["key"]] = row
    return rows


def append_journal(out: Path, rows: Sequence[dict[str, Any]]) -> None:
    """Append finished rows to the journal, whole lines, signals held meanwhile."""
    text = "".join(json.dumps(row, sort_keys=True) + "\n" for row in rows)
    path = out / "journal.jsonl"
    with signals_deferred(), open(path, "a+b") as fh:
        if fh.tell() > 0:  # after a torn last line (a killed process), start a new line
            fh.seek(-1, os.SEEK_END)
            if fh.read(1) != b"\n":
                text = "\n" + text
        fh.write(text.encode("utf-8"))
        fh.flush()
        os.fsync(fh.fileno())


def columns(study: Study) -> list[str]:
    """The columns of results.csv."""
    return [
        "index",
        "key",
        *(v.name for v in study.variables),
        "status",
        "stop_time",
        "end_time",
        "steps",
        *(m.name for m in study.metrics),
        "error",
    ]


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)
    return str(value)


def results_csv(study: Study, rows: Sequence[dict[str, Any]]) -> str:
    """The text of results.csv: a header, then one row per case in case order."""
    header = columns(study)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for row in sorted(rows, key=lambda r: r["index"]):
        writer.writerow([_cell(row[c]) for c in header])
    return buffer.getvalue()


def read_results(path: str | Path) -> list[dict[str, str]]:
    """The rows of a results.csv as text cells by column."""
    with open(path, encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))


def summary_text(
    study: Study, rows: Sequence[dict[str, Any]], total: int, facts: Sequence[str]
) -> str:
    """summary.md: what ran, the cases by status, each metric's range, the first errors."""
    lines = [f"# Study {study.name}", ""]
    if study.description:
        lines += [study.description, ""]
    lines += [f"- {fact}" for fact in facts] + [""]
    lines += ["| status | cases |", "| --- | --- |"]
    for status in STATUS:
        lines.append(f"| {status} | {sum(r['status'] == status for r in rows)} |")
    lines.append(f"| not run | {total - len(rows)} |")
    lines += [
        "",
        "| metric | min | at case | max | at case | defined in |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for m in study.metrics:
        values = [(r[m.name], r["index"]) for r in rows if not math.isnan(r[m.name])]
        if not values:
            lines.append(f"| {m.name} | - | - | - | - | 0 cases |")
            continue
        low, high = min(values), max(values)
        lines.append(
            f"| {m.name} | {low[0]:.6g} | {low[1]} | {high[0]:.6g} | {high[1]} | "
            f"{len(values)} cases |"
        )
    errors = [r for r in sorted(rows, key=lambda r: r["index"]) if r["error"]]
    if errors:
        lines += ["", f"First errors (of {len(errors)}):", ""]
        lines += [f"- case {r['index']}: {r['error']}" for r in errors[:5]]
    return "\n".join(lines) + "\n"


def heatmap(study: Study, plot: Plot, rows: Sequence[dict[str, Any]], path: Path) -> Path | None:
    """A heat map of ``plot.metric`` over two variables, contours at ``plot.levels``.

    A full grid of the two variables is drawn cell by cell (other variables at their first
    value); scattered cases (random, Latin hypercube) as a triangulated field with the
    cases marked. Failed cases are crosses. None when matplotlib is missing or too few
    cases have a value.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    others = [v for v in study.variables if v.name not in (plot.x, plot.y)]
    first = {v.name: v.grid()[0] for v in others if v.values is not None or v.count is not None}
    chosen = [r for r in rows if all(r[k] == v for k, v in first.items())]
    good = [r for r in chosen if not math.isnan(r[plot.metric])]
    if len(good) < 3:
        return None
    x = np.array([r[plot.x] for r in good])
    y = np.array([r[plot.y] for r in good])
    z = np.array([r[plot.metric] for r in good])
    xs = np.unique([r[plot.x] for r in chosen])
    ys = np.unique([r[plot.y] for r in chosen])
    fig, ax = plt.subplots(figsize=(7, 5.2))
    mesh: Any
    draw: Any
    if len(xs) * len(ys) == len(chosen) and len(xs) > 1 and len(ys) > 1:  # a full grid
        grid = np.full((len(ys), len(xs)), np.nan)  # cells without a value stay blank
        grid[np.searchsorted(ys, y), np.searchsorted(xs, x)] = z
        mesh = ax.pcolormesh(xs, ys, grid, shading="nearest", cmap="viridis")
        contour_args: tuple[Any, ...] = (xs, ys, grid)
        draw = ax.contour
    else:
        mesh = ax.tricontourf(x, y, z, levels=20, cmap="viridis")
        ax.plot(x, y, "k.", markersize=2)
        contour_args, draw = (x, y, z), ax.tricontour
    if (
        plot.levels
        and float(np.nanmin(z)) < max(plot.levels)
        and float(np.nanmax(z)) > min(plot.levels)
    ):
        lines = draw(*contour_args, levels=sorted(plot.levels), colors="red", linewidths=2)
        ax.clabel(lines, fmt=lambda v: f"{plot.metric} = {v:g}", fontsize=8)
    failed = [r for r in chosen if math.isnan(r[plot.metric])]
    if failed:
        ax.plot(
            [r[plot.x] for r in failed],
            [r[plot.y] for r in failed],
            "rx",
            markersize=5,
            label=f"no value ({len(failed)} cases)",
        )
        ax.legend(loc="upper left", fontsize=7)
    fig.colorbar(mesh, ax=ax, label=plot.metric)
    ax.set_xlabel(plot.x)
    ax.set_ylabel(plot.y)
    fixed = ", ".join(f"{k} = {v:g}" for k, v in first.items())
    ax.set_title(
        f"{study.name}: {plot.metric} over {len(chosen)} cases" + (f" ({fixed})" if fixed else ""),
        fontsize=9,
    )
    fig.tight_layout()
    with replaced_at_the_end(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
    return path
