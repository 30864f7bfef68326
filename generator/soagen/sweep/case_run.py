"""One case of a study: its scenario, its run, and the row of results it leaves.

Runs wherever the case is sent (this process, or a Dask worker): it uses a generated model
folder and the runtime alone. A case never raises for what goes wrong in it: a value out
of range, an input that cannot be computed, a singular mass matrix, an integrator that
stops early, a NaN, any exception of the runtime: each is a row with its status and error.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from soagen.model.expressions import ExpressionError, parse_expression, show
from soagen.runtime.columns import joint_names
from soagen.runtime.integrate import IntegrationStop
from soagen.runtime.model import GeneratedModel
from soagen.runtime.outputs import derived_value, trajectory_table
from soagen.runtime.scenario import run
from soagen.runtime.scenario_file import (
    ATOL_RANGE,
    MAX_INITIAL,
    RTOL_RANGE,
    InputFunction,
    Scenario,
    evaluate_expression,
    expression_input,
    one_line,
)
from soagen.sweep.cases import Case
from soagen.sweep.study import Metric, Setting

STATUS = ("complete", "stopped", "incomplete", "failed")
"""A case's status: ran to its end; ended by the stop condition; ended early (its error
says why, its metrics cover what was computed); failed before running (no metrics)."""


class CaseError(ValueError):
    """A case that cannot be run (a value out of range, ...): one line, becomes its row."""


@dataclass(frozen=True)
class Outcome:
    """What a case leaves: its row, the seconds it took, its trajectory CSV if asked."""

    row: dict[str, Any]
    seconds: float
    trajectory: str | None = None
    final: bool = True
    """False for a case lost with its worker: its row is kept, never journaled (--resume
    runs it again)."""


def _value(setting: Setting, spec: Any, values: Mapping[str, float]) -> float:
    """A number, or an expression of the variables evaluated at this case's values."""
    if not isinstance(spec, str):
        return float(spec)
    try:
        out = evaluate_expression(parse_expression(spec), values)
    except (ArithmeticError, ValueError, ExpressionError) as exc:
        raise CaseError(
            f"{setting.where}: {setting.label} = {show(spec)} cannot be computed here: {exc}"
        ) from None
    if not math.isfinite(out):
        raise CaseError(f"{setting.where}: {setting.label} = {show(spec)} is {out} here")
    return out


def _check_range(setting: Setting, value: float) -> float:
    """The scenario's own bounds on a setting (docs/scenarios.md), per case."""
    key = setting.path[0]
    bounds = {"rtol": RTOL_RANGE, "atol": ATOL_RANGE}
    if key in bounds and not bounds[key][0] <= value <= bounds[key][1]:
        problem = f"{value:g} is outside [{bounds[key][0]:g}, {bounds[key][1]:g}]"
    elif key in ("duration", "output_step", "time_limit") and not value > 0:
        problem = f"{value:g} is not > 0"
    elif key == "max_steps" and not (value >= 1 and value == int(value)):
        problem = f"{value:g} is not a whole number >= 1"
    elif key == "initial" and abs(value) > MAX_INITIAL:
        problem = f"{value:g} is beyond {MAX_INITIAL:g} in magnitude"
    else:
        return value
    raise CaseError(f"{setting.where}: {setting.label}: {problem} for this case")


def _input(setting: Setting, values: Mapping[str, float]) -> InputFunction:
    """An input (or stop) of t and the state, with the case's variables substituted."""
    spec = setting.spec
    if isinstance(spec, dict):
        table = np.array([[_value(setting, v, values) for v in row] for row in spec["table"]])
        if np.any(np.diff(table[:, 0]) <= 0):
            raise CaseError(
                f"{setting.where}: {setting.label}: the table's times do not increase for this case"
            )
        return lambda t, _x: float(np.interp(t, table[:, 0], table[:, 1]))
    if not isinstance(spec, str):
        constant = float(spec)
        return lambda _t, _x: constant

    def failure(problem: str) -> IntegrationStop:
        return IntegrationStop(f"{setting.where}: {setting.label} = {problem}")

    return expression_input(parse_expression(spec), spec, failure, values)


def case_scenario(
    base: Scenario, settings: tuple[Setting, ...], values: Mapping[str, float]
) -> Scenario:
    """The base scenario with the study's settings at this case's values (or :class:`CaseError`)."""
    changes: dict[str, Any] = {}
    parameters, q0, qd0 = dict(base.parameters), dict(base.q0), dict(base.qd0)
    inputs = dict(base.inputs)
    for s in settings:
        head = s.path[0]
        if head in ("inputs", "stop"):
            function = _input(s, values)
            if head == "stop":
                changes["stop"] = (s.spec, function)
            else:
                inputs[s.path[1]] = function
            continue
        value = _check_range(s, _value(s, s.spec, values))
        if head == "parameters":
            parameters[s.path[1]] = value
        elif head == "initial":
            (q0 if s.path[1] == "q" else qd0)[s.path[2]] = value
        elif head == "max_steps":
            changes[head] = int(value)
        else:
            changes[head] = value
    scenario = replace(base, parameters=parameters, q0=q0, qd0=qd0, inputs=inputs, **changes)
    if scenario.duration / scenario.output_step > 1e9:
        raise CaseError(f"{base.file}: output_step: more than 1e9 rows for this case")
    return scenario


def case_parameters(
    base: Scenario, settings: tuple[Setting, ...], values: Mapping[str, float]
) -> dict[str, float]:
    """The parameter overrides of a case (base scenario's and the study's; CaseError if bad)."""
    parameters = dict(base.parameters)
    for s in settings:
        if s.path[0] == "parameters":
            parameters[s.path[1]] = _value(s, s.spec, values)
    return parameters


def start_state(model: GeneratedModel, scenario: Scenario) -> tuple[list[float], np.ndarray]:
    """(p, x0 = [q; qd]) of a scenario, as the runtime starts it (before the closure)."""
    names = model.info["names"]
    p = [
        scenario.parameters.get(n, d)
        for n, d in zip(names["p"], model.parameter_defaults, strict=True)
    ]
    x0 = np.array(
        [scenario.q0.get(n, 0.0) for n in names["q"]]
        + [scenario.qd0.get(n, 0.0) for n in joint_names(model)]
    )
    return p, x0


def mass_matrix_problem(model: GeneratedModel, scenario: Scenario) -> str | None:
    """Why the mass matrix at the initial state is not positive definite (None: it is)."""
    if "mass_matrix" not in model.functions:
        return None
    p, x0 = start_state(model, scenario)
    n = len(model.info["names"]["q"])
    M = np.asarray(model.functions["mass_matrix"](x0[:n], p).full())
    if not np.all(np.isfinite(M)):
        return "the mass matrix at the initial state is not finite"
    eig = np.linalg.eigvalsh((M + M.T) / 2)
    if eig[0] > 1e-12 * abs(eig[-1]):
        return None
    return (
        f"the mass matrix at the initial state is singular or not positive definite "
        f"(eigenvalues {eig[0]:.3g} .. {eig[-1]:.3g}): a zero or negative mass, inertia "
        "or length"
    )


def _series(text: str, header: list[str], table: np.ndarray) -> np.ndarray:
    """A column of the table, or an expression of its columns row by row (NaN if undefined)."""
    if text in header:
        return table[:, header.index(text)]
    expr = parse_expression(text)
    rows = (dict(zip(header, row.tolist(), strict=True)) for row in table)
    return np.array([derived_value(expr, values) for values in rows])


def _crossing(t: np.ndarray, column: np.ndarray, level: float, above: bool) -> float:
    """The first time (s) ``column`` is above (below) ``level``, linear between rows (or NaN)."""
    side = column > level if above else column < level
    hits = np.flatnonzero(side)
    if not hits.size:
        return math.nan
    k = int(hits[0])
    if k == 0 or not np.isfinite(column[k - 1]):
        return float(t[k])
    c0, c1 = column[k - 1], column[k]
    return float(t[k - 1] + (level - c0) / (c1 - c0) * (t[k] - t[k - 1]))


def metric_value(metric: Metric, header: list[str], table: np.ndarray) -> float:
    """A metric over the run's rows (NaN values ignored; NaN if nothing is defined)."""
    series = [_series(text, header, table) for text in metric.of]
    if not len(table):
        return math.nan
    if metric.op.startswith("first_"):
        t = table[:, 0]
        times = [_crossing(t, s, metric.value, metric.op == "first_above") for s in series]
        found = [x for x in times if not math.isnan(x)]
        return min(found) if found else math.nan
    if metric.op == "final":  # each column's last defined value, the largest of them
        finals = [float(s[~np.isnan(s)][-1]) for s in series if np.any(~np.isnan(s))]
        return max(finals) if finals else math.nan
    data = np.concatenate(series)
    data = data[~np.isnan(data)]
    if not data.size:
        return math.nan
    if metric.op == "max_abs":
        return float(np.max(np.abs(data)))
    if metric.op == "max":
        return float(np.max(data))
    return float(np.min(data)) if metric.op == "min" else float(np.mean(data))


def _row(case: Case, names: list[str], metrics: tuple[Metric, ...]) -> dict[str, Any]:
    row: dict[str, Any] = {"index": case.index, "key": case.key}
    row.update({name: case.values[name] for name in names})
    row.update({"status": "failed", "stop_time": math.nan, "end_time": math.nan, "steps": 0})
    row.update({m.name: math.nan for m in metrics})
    row["error"] = ""
    return row


def refused(case: Case, names: list[str], metrics: tuple[Metric, ...], reason: str) -> Outcome:
    """The row of a case that is not run (failed, with ``reason`` as its error)."""
    row = _row(case, names, metrics)
    row["error"] = one_line(reason)
    return Outcome(row, 0.0)


def trajectory_csv(header: list[str], table: np.ndarray, incomplete: str | None) -> str:
    """The CSV text of a case's trajectory (as trajectory.csv: repr numbers, # incomplete)."""
    lines = [f"# incomplete: {one_line(incomplete)}"] if incomplete else []
    lines.append(",".join(header))
    lines += [",".join(repr(v) for v in row) for row in table.tolist()]
    return "\n".join(lines) + "\n"


def run_case(
    model: GeneratedModel,
    base: Scenario,
    settings: tuple[Setting, ...],
    metrics: tuple[Metric, ...],
    case: Case,
    names: list[str],
    keep_trajectory: bool = False,
    refusal: str | None = None,
) -> Outcome:
    """Run one case and reduce it to its row. Raises only KeyboardInterrupt (Ctrl-C).

    ``refusal``: the case is not run; its row is failed with this error (e.g. parameters
    the topology rejects, checked where the topology is at hand).
    """
    if refusal is not None:
        return refused(case, names, metrics, refusal)
    start = time.perf_counter()
    row = _row(case, names, metrics)
    try:
        scenario = case_scenario(base, settings, case.values)
        problem = mass_matrix_problem(model, scenario)
        if problem:
            raise CaseError(problem)
        result = run(model, scenario, progress=False)
        if result.interrupted:
            raise KeyboardInterrupt
        traj = result.trajectory
        row["steps"] = int(traj.steps)
        row["end_time"] = float(traj.t_out[-1]) if traj.t_out.size else 0.0
        header, table = trajectory_table(result)
        for m in metrics:
            row[m.name] = metric_value(m, header, table)
    except CaseError as exc:
        row["error"] = one_line(str(exc))
        return Outcome(row, time.perf_counter() - start)
    except (KeyboardInterrupt, SystemExit):
        raise
    except Exception as exc:  # the runtime's or casadi's: this case's error, not the sweep's
        row["error"] = one_line(f"{type(exc).__name__}: {exc}")
        return Outcome(row, time.perf_counter() - start)
    if traj.incomplete:
        row["status"], row["error"] = "incomplete", one_line(traj.incomplete)
    elif traj.stopped:
        row["status"], row["stop_time"] = "stopped", row["end_time"]
    else:
        row["status"] = "complete"
    text = trajectory_csv(header, table, traj.incomplete) if keep_trajectory else None
    return Outcome(row, time.perf_counter() - start, text)
