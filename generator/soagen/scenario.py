"""Scenarios for ``soagen simulate``: initial state in physical terms and input histories.

A scenario file (YAML)::

    duration: 1.5            # s
    output_step: 0.01        # s between CSV rows (default 0.01)
    rtol: 1e-9               # integrator tolerances (defaults 1e-9)
    atol: 1e-9
    parameters: {h: 0.2}     # overrides of the model's parameter defaults
    initial:
      q: {link1: 0.1}        # joint positions by name (rad, m); others 0
      qd: {link1: 0.0}       # joint velocities by name; others 0
    inputs:                  # by input name (model.json names.tau); others 0
      tau_link1: 0.5                       # a constant
      tau_link2: "1.0*sin(2*t)"            # an expression of t
      tau_link3: {table: [[0, 0], [1, 2]]} # piecewise linear in t, held after the end

Closed chains start from the nearest consistent state (Gauss-Newton on the closure, qd
projected onto G qd = 0); the report says how far the state had to move.
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from soagen.expressions import MATH_FUNCTIONS, ExpressionError, parse_expression
from soagen.runtime import GeneratedModel, Trajectory, simulate


class ScenarioError(ValueError):
    """A scenario that cannot be run; ``str()`` is the one-line report with its fix."""


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario: times (s), tolerances, parameters, initial state, inputs u(t)."""

    duration: float
    output_step: float
    rtol: float
    atol: float
    parameters: dict[str, float]
    q0: dict[str, float]
    qd0: dict[str, float]
    inputs: dict[str, Callable[[float], float]]


def _input_function(name: str, spec: Any, file: str) -> Callable[[float], float]:
    if isinstance(spec, bool):
        raise ScenarioError(f"{file}: input {name!r} is a boolean (give a number or expression)")
    if isinstance(spec, int | float):
        return lambda _t, v=float(spec): v
    if isinstance(spec, str):
        try:
            expr = parse_expression(spec)
        except ExpressionError as exc:
            raise ScenarioError(
                f"{file}: input {name!r}: {exc} (write an expression of t)"
            ) from exc
        if expr.names - {"t"}:
            raise ScenarioError(
                f"{file}: input {name!r} uses {sorted(expr.names - {'t'})} "
                "(only t is known in scenario expressions)"
            )
        return lambda t: float(expr.evaluate({"t": t}, MATH_FUNCTIONS))
    if isinstance(spec, dict) and set(spec) == {"table"}:
        table = np.asarray(spec["table"], dtype=float)
        if table.ndim != 2 or table.shape[1] != 2 or np.any(np.diff(table[:, 0]) <= 0):
            raise ScenarioError(
                f"{file}: input {name!r}: table must be rows [t, value] with increasing t"
            )
        return lambda t: float(np.interp(t, table[:, 0], table[:, 1]))
    raise ScenarioError(
        f"{file}: input {name!r} must be a number, an expression of t, or "
        "{table: [[t, value], ...]}"
    )


def load_scenario(path: str | Path, model: GeneratedModel) -> Scenario:
    """Read and check a scenario file against the model's names."""
    file = str(path)
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ScenarioError(f"{file}: cannot read the scenario: {exc}".splitlines()[0]) from exc
    allowed = {
        "duration",
        "output_step",
        "rtol",
        "atol",
        "parameters",
        "initial",
        "inputs",
        "description",
    }
    if not isinstance(data, dict) or set(data) - allowed:
        extra = sorted(set(data) - allowed) if isinstance(data, dict) else []
        raise ScenarioError(
            f"{file}: unknown scenario keys {extra} (allowed: {', '.join(sorted(allowed))})"
        )
    names = model.info["names"]
    initial = data.get("initial") or {}
    for key, known in (("q", names["q"]), ("qd", names["q"])):
        for name in initial.get(key) or {}:
            if name not in known:
                raise ScenarioError(
                    f"{file}: initial {key} names unknown joint {name!r} "
                    f"(joints: {', '.join(known)})"
                )
    inputs = data.get("inputs") or {}
    for name in inputs:
        if name not in names["tau"]:
            raise ScenarioError(
                f"{file}: unknown input {name!r} (inputs: {', '.join(names['tau']) or 'none'})"
            )
    for name in data.get("parameters") or {}:
        if name not in names["p"]:
            raise ScenarioError(
                f"{file}: unknown parameter {name!r} (parameters: "
                f"{', '.join(names['p']) or 'none'})"
            )
    duration = float(data.get("duration", 1.0))
    if not duration > 0:
        raise ScenarioError(f"{file}: duration must be > 0 s")
    return Scenario(
        duration=duration,
        output_step=float(data.get("output_step", 0.01)),
        rtol=float(data.get("rtol", 1e-9)),
        atol=float(data.get("atol", 1e-9)),
        parameters={k: float(v) for k, v in (data.get("parameters") or {}).items()},
        q0={k: float(v) for k, v in (initial.get("q") or {}).items()},
        qd0={k: float(v) for k, v in (initial.get("qd") or {}).items()},
        inputs={k: _input_function(k, v, file) for k, v in inputs.items()},
    )


@dataclass
class Run:
    """A finished simulation: the trajectory, its inputs and parameters, the start shift."""

    model: GeneratedModel
    scenario: Scenario
    trajectory: Trajectory
    p: list[float]
    moved_by: float


def run(model: GeneratedModel, scenario: Scenario) -> Run:
    """Make the initial state consistent, then integrate (soagen.runtime.simulate)."""
    names = model.info["names"]
    p = [scenario.parameters.get(n, d) for n, d in zip(names["p"], model.parameter_defaults,
                                                       strict=True)]  # fmt: skip
    x0 = np.array([scenario.q0.get(n, 0.0) for n in names["q"]]
                  + [scenario.qd0.get(n, 0.0) for n in names["q"]])  # fmt: skip

    def u(t: float) -> np.ndarray:
        return np.array([scenario.inputs[n](t) if n in scenario.inputs else 0.0
                         for n in names["tau"]])  # fmt: skip

    traj = simulate(model, x0, scenario.duration, u, p, rtol=scenario.rtol, atol=scenario.atol,
                    h_max=scenario.output_step)  # fmt: skip
    return Run(model, scenario, traj, p, float(np.abs(traj.x[0] - x0).max()))


def _resample(run_: Run) -> tuple[np.ndarray, np.ndarray]:
    """States at the output times (linear interpolation of accepted steps, h <= output)."""
    t_out = np.arange(0.0, run_.scenario.duration + 1e-12, run_.scenario.output_step)
    traj = run_.trajectory
    x = np.column_stack([np.interp(t_out, traj.t, traj.x[:, k]) for k in range(traj.x.shape[1])])
    return t_out, x


def write_outputs(run_: Run, out_dir: Path) -> tuple[Path, Path | None]:
    """``trajectory.csv`` with named columns (and ``trajectory.png`` when matplotlib is there)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    F, names, p = run_.model.functions, run_.model.info["names"], run_.p
    t_out, xs = _resample(run_)
    n = len(names["q"])
    header = ["t", *names["q"], *(f"{q}_d" for q in names["q"]), *(f"{q}_dd" for q in names["q"]),
              *names["tau"], "E_kin", "E_pot", "E_total"]  # fmt: skip
    wrench_cols = 0
    if "grasp_wrenches" in F:
        wrench_cols = F["grasp_wrenches"].size2_out(0)
        header += [f"grasp{g}_{c}" for g in range(wrench_cols)
                   for c in ("tx", "ty", "tz", "fx", "fy", "fz")]  # fmt: skip
    rows = []
    for t, x in zip(t_out, xs, strict=True):
        u = [run_.scenario.inputs[k](t) if k in run_.scenario.inputs else 0.0 for k in names["tau"]]
        qdd = F["fd"](x[:n], x[n:], u, p).full().ravel()
        kin, pot = (float(v) for v in F["energy"](x[:n], x[n:], p))
        row = [t, *x, *qdd, *u, kin, pot, kin + pot]
        if wrench_cols:
            row += list(F["grasp_wrenches"](x[:n], x[n:], u, p).full().T.ravel())
        rows.append(row)
    csv_path = out_dir / "trajectory.csv"
    with open(csv_path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows([[f"{v:.12g}" for v in row] for row in rows])
    return csv_path, _plot(np.array(rows), header, n, out_dir / "trajectory.png")


def _plot(rows: np.ndarray, header: list[str], n: int, path: Path) -> Path | None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    panels = 4 if "grasp0_fx" in header else 3
    fig, axes = plt.subplots(panels, 1, figsize=(8, 2.6 * panels), sharex=True)
    t = rows[:, 0]
    for k in range(n):
        axes[0].plot(t, rows[:, 1 + k], label=header[1 + k])
        axes[1].plot(t, rows[:, 1 + n + k], label=header[1 + n + k])
    axes[0].set_ylabel("q (rad, m)")
    axes[1].set_ylabel("qd (rad/s, m/s)")
    for name in ("E_kin", "E_pot", "E_total"):
        axes[2].plot(t, rows[:, header.index(name)], label=name)
    axes[2].set_ylabel("energy (J)")
    if panels == 4:
        for k, name in enumerate(header):
            if name.startswith("grasp") and name[-2:] in ("fx", "fy", "fz"):
                axes[3].plot(t, rows[:, k], label=name)
        axes[3].set_ylabel("grasp force (N)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6, ncol=4, loc="upper right")
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def describe(run_: Run, paths: Mapping[str, Path | None]) -> str:
    """One-paragraph summary of a run for the terminal."""
    traj = run_.trajectory
    kin, pot = (float(v) for v in run_.model.functions["energy"](
        traj.x[0, : traj.x.shape[1] // 2], traj.x[0, traj.x.shape[1] // 2 :], run_.p))  # fmt: skip
    lines = [
        f"{run_.model.info['name']}: {run_.scenario.duration} s in {len(traj.t) - 1} steps "
        f"(rtol {run_.scenario.rtol:g}); initial energy {kin + pot:.6g} J",
        f"initial state moved by {run_.moved_by:.2e} to satisfy the closure"
        if "closure" in run_.model.functions
        else "tree: no closure to satisfy",
    ]
    lines += [f"wrote {p}" for p in paths.values() if p is not None]
    return "\n".join(lines)
