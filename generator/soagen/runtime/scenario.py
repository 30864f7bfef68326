"""Scenarios for ``soagen simulate``: initial state in physical terms and input histories.

docs/scenarios.md describes every key with an example. In short::

    duration: 1.5            # s
    output_step: 0.01        # s between CSV rows (default 0.01); the end is always a row
    rtol: 1e-9               # integrator tolerances (defaults 1e-9)
    atol: 1e-9
    max_steps: 1000000       # limits of the run (defaults: see docs/scenarios.md)
    time_limit: 600          # wall-clock s
    parameters: {h: 0.2}     # overrides of the model's parameter defaults
    initial:
      q: {link1: 0.1}        # positions by name (rad, m; model.json names.q); others 0
      qd: {link1: 0.0}       # joint velocities by joint name; others 0
    inputs:                  # by input name (model.json names.tau); others 0
      tau_link1: 0.5                       # a constant
      tau_link2: "1.0*sin(2*t)"            # an expression of t
      tau_link3: {table: [[0, 0], [1, 2]]} # piecewise linear in t, held after the end
      tau_link4: "-5*(link4 - 0.2) - 0.5*link4_d"   # state feedback (names.q, names.qd)
    stop: "link1**2 - 1"     # end the run where positive (t, names.q, names.qd)
    outputs:                 # derived CSV columns: expressions of t and other columns
      LTR: "(fl_normal - fr_normal) / (fl_normal + fr_normal)"
    plots:                   # panels of the PNG (default: pose, speeds, forces, energy)
      - [fl_normal, fr_normal]         # columns against t
      - {x: load0_x, y: [load0_y]}     # or against another column (a path)

Every value is checked by :func:`load_scenario` (one line ``file:line: key: problem
(fix)``, :class:`ScenarioError`). :func:`run` never raises for what happens while
integrating: an early end is ``Run.incomplete`` (one line) with what was computed, and
:func:`write_outputs` marks the CSV (first line ``# incomplete: <reason>``) and the plot.
Closed chains start from the nearest consistent state (Gauss-Newton on the closure, qd
projected onto G qd = 0); the report says how far the state had to move.
"""

from __future__ import annotations

import csv
import difflib
import math
import os
import sys
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from soagen.model.expressions import MATH_FUNCTIONS, ExpressionError, parse_expression, show
from soagen.model.topology import Topology, TopologyError, check_parameter_values, load_yaml
from soagen.runtime.model import (
    GeneratedModel,
    IntegrationStop,
    Limits,
    OutputGrid,
    Trajectory,
    simulate,
)


class ScenarioError(ValueError):
    """A scenario that cannot be run; ``str()`` is the one-line report with its fix."""

    line: int | None = None
    """The line of the scenario file it is about (None: the file as a whole)."""


InputFunction = Callable[[float, Mapping[str, float]], float]
"""An input's value at time t (s) and state (coordinate and rate names -> values)."""

RTOL_RANGE = (1e-13, 1e-2)
"""Accepted relative tolerances: below 1e-13 double precision cannot follow, above 1e-2
the trajectory means little."""
ATOL_RANGE = (1e-15, 1.0)
"""Accepted absolute tolerances (in the state's units: rad, m, rad/s, m/s)."""
MAX_INITIAL = 1e6
"""Largest magnitude of an initial coordinate or rate (rad, m, rad/s, m/s)."""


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
    inputs: dict[str, InputFunction]
    outputs: dict[str, Any] = field(default_factory=dict)
    """Derived columns: name -> parsed expression over t and the other columns."""
    plots: list[dict[str, Any]] = field(default_factory=list)
    """PNG panels: {"x": column or "t", "y": [columns]}; empty: the default four."""
    stop: tuple[str, InputFunction] | None = None
    """(text, condition of t and the state): the run ends where it is first positive."""
    max_steps: int | None = None
    """Most integrator steps (None: the runtime's default, see soagen.runtime.model.Limits)."""
    time_limit: float | None = None
    """Most wall-clock seconds for the integration (None: no limit)."""
    file: str = "<scenario>"

    def output_times(self) -> np.ndarray:
        """0, output_step, 2 output_step, ... (s), and ``duration`` always the last row."""
        return OutputGrid(self.output_step, self.duration).array()


class _Doc:
    """Error reports located in a scenario file: ``file:line: problem (fix)``."""

    def __init__(self, file: str, located: Any) -> None:
        self.file, self.located = file, located

    def error(self, path: tuple[Any, ...], problem: str, fix: str) -> ScenarioError:
        line = self.located.line(path) if self.located is not None else None
        where = f"{self.file}:{line}" if line else self.file
        key = ".".join(str(k) for k in path)
        error = ScenarioError(_one_line(f"{where}: {key + ': ' if key else ''}{problem} ({fix})"))
        error.line = line
        return error


def _one_line(text: str) -> str:
    return " ".join(str(text).split("\n"))


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, int | float):
        return f"the number {value!r}"
    if isinstance(value, str):
        return f"the string {show(value)}"
    return "a list" if isinstance(value, list) else "a mapping" if isinstance(value, dict) else (
        "nothing" if value is None else f"a {type(value).__name__}"
    )  # fmt: skip


def _number(doc: _Doc, path: tuple[Any, ...], value: Any, limit: float = 1e300) -> float:
    """A finite float of magnitude <= limit from a YAML value, else a located error."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise doc.error(path, f"expected a number, got {_kind(value)}", "write a number")
    try:
        out = float(value)
    except OverflowError:
        out = math.inf
    if not math.isfinite(out) or abs(out) > limit:
        raise doc.error(path, f"{value!r} is not a finite number of magnitude <= {limit:g}",
                        "write a finite number")  # fmt: skip
    return out


def _mapping(doc: _Doc, path: tuple[Any, ...], value: Any, what: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise doc.error(path, f"expected a mapping, got {_kind(value)}", f"write {what}")
    return value


def _evaluate(expr: Any, env: Mapping[str, float]) -> float:
    """A scenario expression's real value; ValueError/ArithmeticError when it has none."""
    try:
        value = expr.evaluate(env, MATH_FUNCTIONS)
    except TypeError as exc:
        raise ValueError("the result is not a real number") from exc
    if isinstance(value, complex):
        raise ValueError("the result is not a real number")
    return float(value)


def _input_function(
    doc: _Doc, path: tuple[Any, ...], spec: Any, state: frozenset[str]
) -> InputFunction:
    """A function of (t, x) from a scenario value; ``path`` locates it in errors.

    While running, a value that cannot be computed (division by zero, a math domain
    error, an overflow, NaN) raises :class:`soagen.runtime.model.IntegrationStop` naming the
    file, the key and the time.
    """
    label = ".".join(map(str, path))
    line = doc.located.line(path) if doc.located is not None else None
    where = f"{doc.file}:{line}" if line else doc.file

    def _failure(problem: str) -> IntegrationStop:
        stop = IntegrationStop(
            f"{where}: {label} = {problem} (fix the expression for every t and state of the run)"
        )
        stop.problem = problem  # type: ignore[attr-defined]
        return stop

    if isinstance(spec, bool):
        raise doc.error(path, "is a boolean", "give a number or an expression of t")
    if isinstance(spec, int | float):
        v = _number(doc, path, spec)
        return lambda _t, _x: v
    if isinstance(spec, str):
        try:
            expr = parse_expression(spec)
        except ExpressionError as exc:
            raise doc.error(path, str(exc), "write an expression of t") from exc
        unknown = sorted(expr.names - {"t"} - state)
        if unknown:
            raise doc.error(
                path,
                f"uses unknown names {unknown}",
                "scenario expressions know t, the coordinates names.q and rates names.qd",
            )

        def value(t: float, x: Mapping[str, float]) -> float:
            try:
                out = _evaluate(expr, {**x, "t": t})
            except (ArithmeticError, ValueError) as exc:
                reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                raise _failure(
                    f"{show(spec)} cannot be computed at t = {t:.9g} s: {reason}"
                ) from None
            if not math.isfinite(out):
                raise _failure(f"{show(spec)} is {out} at t = {t:.9g} s")
            return out

        return value
    if isinstance(spec, dict) and set(spec) == {"table"} and isinstance(spec["table"], list):
        rows = spec["table"]
        if not rows or not all(isinstance(r, list) and len(r) == 2 for r in rows):
            raise doc.error((*path, "table"), "must be rows [t, value]",
                            "write table: [[0, 0], [1, 2], ...]")  # fmt: skip
        table = np.array(
            [[_number(doc, (*path, "table", i, j), v) for j, v in enumerate(r)]
             for i, r in enumerate(rows)]
        )  # fmt: skip
        if np.any(np.diff(table[:, 0]) <= 0):
            raise doc.error((*path, "table"), "the times must increase", "sort the rows by t")
        return lambda t, _x: float(np.interp(t, table[:, 0], table[:, 1]))
    raise doc.error(
        path,
        f"got {_kind(spec)}",
        "give a number, an expression of t, or {table: [[t, value], ...]}",
    )


def joint_names(model: GeneratedModel) -> list[str]:
    """The joints' coordinate names (those of qd): q without the rolling contacts."""
    return [n.removesuffix("_d") for n in model.info["names"]["qd"]]


SCENARIO_KEYS = (
    "description",
    "duration",
    "output_step",
    "rtol",
    "atol",
    "max_steps",
    "time_limit",
    "parameters",
    "initial",
    "inputs",
    "stop",
    "outputs",
    "plots",
)
"""Every key of a scenario file (docs/scenarios.md describes each)."""


def _read(path: str | Path) -> tuple[Any, _Doc]:
    """Plain data of a scenario file (YAML 1.2 numbers, lines tracked) and its reporter."""
    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(
            _one_line(f"{file}: cannot read the scenario: {exc} (check the path)")
        ) from None
    if not text.strip():
        return {}, _Doc(file, None)
    try:
        data, located = load_yaml(text, file)
    except TopologyError as exc:  # YAML syntax, tags, nesting: the topology loader's words
        raise ScenarioError(str(exc).replace("a topology file", "a scenario file")) from None
    return data, _Doc(file, located)


def load_scenario(
    path: str | Path, model: GeneratedModel, topology: Topology | None = None
) -> Scenario:
    """Read and check a scenario file against the model's names.

    Every value is checked before anything runs; a problem raises :class:`ScenarioError`
    ``file:line: key: problem (fix)``, the first in line order when there are several
    (each key is checked on its own). With ``topology`` (the model's source), parameter
    overrides are rechecked by the topology's own rules (masses >= 0, inertias valid,
    rates >= 0); without it, the mass matrix at the initial state must be positive
    definite. Inputs and the stop condition are evaluated once at t = 0.
    """
    data, doc = _read(path)
    if not isinstance(data, dict):
        raise doc.error((), f"the scenario is {_kind(data)}", "write a mapping of keys: values")
    names = model.info["names"]
    state = frozenset(names["q"]) | frozenset(names["qd"])
    errors: list[ScenarioError] = []

    def attempt(check: Callable[[], Any], default: Any) -> Any:
        try:
            return check()
        except ScenarioError as exc:
            errors.append(exc)
            return default

    attempt(lambda: _check_keys(data, doc), None)
    times = attempt(lambda: _times(data, doc), (1.0, 0.01))
    tolerances = attempt(lambda: _tolerances(data, doc), {"rtol": 1e-9, "atol": 1e-9})
    limits = attempt(lambda: _limits(data, doc), (None, None))
    parameters = attempt(lambda: _parameter_values(data, doc, names["p"]), {})
    start = attempt(lambda: _initial(data, doc, names["q"], joint_names(model)),
                    {"q": {}, "qd": {}})  # fmt: skip
    inputs = attempt(lambda: _inputs(data, doc, names["tau"], state), {})
    stop = attempt(lambda: _stop(data, doc, state), None)
    columns = output_columns(model)
    failed = len(errors)
    outputs = attempt(lambda: _derived_outputs(data.get("outputs") or {}, columns, doc), {})
    plots = []
    if len(errors) == failed:  # plots may name the outputs
        plots = attempt(lambda: _plots(data.get("plots") or [], [*columns, *outputs], doc), [])
    if errors:
        raise min(errors, key=lambda e: e.line or 0)
    scenario = Scenario(
        duration=times[0],
        output_step=times[1],
        rtol=tolerances["rtol"],
        atol=tolerances["atol"],
        parameters=parameters,
        q0=start["q"],
        qd0=start["qd"],
        inputs=inputs,
        outputs=outputs,
        plots=plots,
        stop=stop,
        max_steps=limits[0],
        time_limit=limits[1],
        file=doc.file,
    )
    _check_start(scenario, model, doc, topology)
    return scenario


def _check_keys(data: dict[str, Any], doc: _Doc) -> None:
    extra = [k for k in data if k not in SCENARIO_KEYS]
    if extra:
        close = difflib.get_close_matches(str(extra[0]), SCENARIO_KEYS, n=1)
        raise doc.error(
            (extra[0],),
            f"unknown scenario keys {extra}",
            (f"did you mean {close[0]!r}? " if close else "")
            + f"allowed: {', '.join(sorted(SCENARIO_KEYS))}",
        )


def _times(data: dict[str, Any], doc: _Doc) -> tuple[float, float]:
    """(duration, output_step) in s."""
    duration = _number(doc, ("duration",), data.get("duration", 1.0))
    if not duration > 0:
        raise doc.error(("duration",), f"must be > 0 s (got {duration:g})", "give a positive time")
    output_step = _number(doc, ("output_step",), data.get("output_step", 0.01))
    if not output_step > 0:
        raise doc.error(("output_step",), f"must be > 0 s (got {output_step:g})",
                        "give the time between CSV rows, e.g. 0.01")  # fmt: skip
    if duration / output_step > 1e9:
        raise doc.error(("output_step",), f"gives {duration / output_step:.3g} rows",
                        "raise output_step (at most 1e9 rows)")  # fmt: skip
    return duration, output_step


def _tolerances(data: dict[str, Any], doc: _Doc) -> dict[str, float]:
    tolerances = {}
    for key, (low, high) in (("rtol", RTOL_RANGE), ("atol", ATOL_RANGE)):
        value = _number(doc, (key,), data.get(key, 1e-9))
        if not low <= value <= high:
            raise doc.error(
                (key,),
                f"{value:g} is outside [{low:g}, {high:g}]",
                f"give {key} between {low:g} and {high:g}; the default is 1e-9",
            )
        tolerances[key] = value
    return tolerances


def _limits(data: dict[str, Any], doc: _Doc) -> tuple[int | None, float | None]:
    """(max_steps, time_limit in wall-clock s); None where not given."""
    max_steps = None
    if data.get("max_steps") is not None:
        value = data["max_steps"]
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise doc.error(("max_steps",), f"got {_kind(value)}", "give a whole number >= 1")
        max_steps = int(value)
    time_limit = None
    if data.get("time_limit") is not None:
        time_limit = _number(doc, ("time_limit",), data["time_limit"])
        if not time_limit > 0:
            raise doc.error(("time_limit",), "must be > 0 s", "give the wall-clock seconds")
    return max_steps, time_limit


def _parameter_values(data: dict[str, Any], doc: _Doc, known: list[str]) -> dict[str, float]:
    parameters = {}
    for name, value in _mapping(doc, ("parameters",), data.get("parameters"),
                                "{name: value, ...}").items():  # fmt: skip
        if name not in known:
            raise doc.error(("parameters", name), f"unknown parameter {name!r}",
                            f"parameters: {', '.join(known) or 'none'}")  # fmt: skip
        parameters[name] = _number(doc, ("parameters", name), value)
    return parameters


def _initial(
    data: dict[str, Any], doc: _Doc, q_names: list[str], qd_names: list[str]
) -> dict[str, dict[str, float]]:
    """{"q": positions by name (rad, m), "qd": rates by joint coordinate (rad/s, m/s)}."""
    initial = _mapping(doc, ("initial",), data.get("initial"), "{q: {name: value}, qd: {...}}")
    for key in initial:
        if key not in ("q", "qd"):
            raise doc.error(("initial", key), f"unknown key {key!r}",
                            "initial has q (positions) and qd (rates)")  # fmt: skip
    start: dict[str, dict[str, float]] = {}
    for key, known in (("q", q_names), ("qd", qd_names)):
        values = _mapping(doc, ("initial", key), initial.get(key), "{name: value, ...}")
        start[key] = {}
        for name, value in values.items():
            if name not in known:
                raise doc.error(("initial", key, name), f"unknown coordinate {name!r}",
                                f"known: {', '.join(known)}")  # fmt: skip
            start[key][name] = _number(doc, ("initial", key, name), value, MAX_INITIAL)
    return start


def _inputs(
    data: dict[str, Any], doc: _Doc, known: list[str], state: frozenset[str]
) -> dict[str, InputFunction]:
    inputs = {}
    for name, spec in _mapping(doc, ("inputs",), data.get("inputs"), "{input: value}").items():
        if name not in known:
            raise doc.error(("inputs", name), f"unknown input {name!r}",
                            f"inputs: {', '.join(known) or 'none'}")  # fmt: skip
        inputs[name] = _input_function(doc, ("inputs", name), spec, state)
    return inputs


def _stop(
    data: dict[str, Any], doc: _Doc, state: frozenset[str]
) -> tuple[str, InputFunction] | None:
    if data.get("stop") is None:
        return None
    if not isinstance(data["stop"], str):
        raise doc.error(("stop",), f"got {_kind(data['stop'])}",
                        "write an expression of t and the state, e.g. 'link1 - 1'")  # fmt: skip
    return data["stop"], _input_function(doc, ("stop",), data["stop"], state)


def _check_start(
    scenario: Scenario, model: GeneratedModel, doc: _Doc, topology: Topology | None
) -> None:
    """Parameters physical, inputs and stop computable at t = 0, mass matrix invertible."""
    if topology is not None and scenario.parameters:
        problem = check_parameter_values(topology, scenario.parameters)
        if problem:
            first = next(iter(scenario.parameters))
            raise doc.error(("parameters", first) if len(scenario.parameters) == 1
                            else ("parameters",), f"with these values {problem}",
                            "give physical values")  # fmt: skip
    p, x0 = _start(model, scenario)
    at = state_values(model, x0)
    for name, function in [*scenario.inputs.items(),
                           *([("stop", scenario.stop[1])] if scenario.stop else [])]:  # fmt: skip
        path = ("stop",) if name == "stop" else ("inputs", name)
        try:
            function(0.0, at)
        except IntegrationStop as exc:
            problem = getattr(exc, "problem", str(exc))
            raise doc.error(
                path, problem, "fix the expression for every t and state of the run"
            ) from None
    n = len(model.info["names"]["q"])
    if "mass_matrix" in model.functions:
        M = model.functions["mass_matrix"](x0[:n], p).full()
        eig = np.linalg.eigvalsh((M + M.T) / 2) if np.all(np.isfinite(M)) else np.array([np.nan])
        if not eig[0] > 1e-12 * abs(eig[-1]):
            shown = (
                "not finite" if np.isnan(eig[0]) else f"eigenvalues {eig[0]:.3g} .. {eig[-1]:.3g}"
            )
            changed = ", ".join(f"{k} = {v:g}" for k, v in scenario.parameters.items())
            raise doc.error(
                ("parameters",) if scenario.parameters else ("initial",),
                f"the mass matrix at the initial state is singular or not positive definite "
                f"({shown})" + (f" with {changed}" if changed else ""),
                "give every mass, inertia and length a physical (positive) value",
            )


def _derived_outputs(spec: Any, columns: list[str], doc: _Doc) -> dict[str, Any]:
    """Parse the ``outputs`` mapping: each an expression of t and earlier columns."""
    if not isinstance(spec, dict):
        raise doc.error(("outputs",), f"got {_kind(spec)}",
                        "map names to expressions of the columns")  # fmt: skip
    known, out = {"t", *columns}, {}
    for name, text in spec.items():
        path = ("outputs", name)
        if name in known:
            raise doc.error(path, f"output {name!r} is already a column", "rename it")
        if isinstance(text, bool) or not isinstance(text, str | int | float):
            raise doc.error(path, f"got {_kind(text)}", "write an expression of the columns")
        try:
            expr = parse_expression(str(text))
        except ExpressionError as exc:
            raise doc.error(path, str(exc), "write an expression of the columns") from exc
        unknown = sorted(expr.names - known)
        if unknown:
            raise doc.error(
                path,
                f"uses unknown columns {unknown}",
                "use t, the CSV's columns and outputs defined above it",
            )
        out[str(name)] = expr
        known.add(str(name))
    return out


def _plots(spec: Any, columns: list[str], doc: _Doc) -> list[dict[str, Any]]:
    """Parse ``plots``: a list of panels, each [columns] or {x: column, y: [columns]}."""
    panels = []
    for k, panel in enumerate(spec if isinstance(spec, list) else [None]):
        path = ("plots", k) if isinstance(spec, list) else ("plots",)
        if isinstance(panel, list):
            panel = {"x": "t", "y": panel}
        if not isinstance(panel, dict) or set(panel) - {"x", "y"} or "y" not in panel:
            raise doc.error(path, "must be [columns] or {x: column, y: [...]}",
                            "write e.g. [E_total] or {x: load0_x, y: [load0_y]}")  # fmt: skip
        ys = panel["y"] if isinstance(panel["y"], list) else [panel["y"]]
        for name in [panel.get("x", "t"), *ys]:
            if not isinstance(name, str) or (name != "t" and name not in columns):
                raise doc.error(path, f"names unknown column {name!r}",
                                "use t, a CSV column or an output")  # fmt: skip
        panels.append({"x": panel.get("x", "t"), "y": [str(y) for y in ys]})
    return panels


@dataclass
class Run:
    """A simulation: the trajectory, its inputs and parameters, the start shift.

    ``incomplete`` is None for a run that reached its end (or its stop condition), else
    the one-line reason it ended early (the trajectory holds what was computed up to
    then); ``interrupted`` is true when that reason is Ctrl-C.
    """

    model: GeneratedModel
    scenario: Scenario
    trajectory: Trajectory
    p: list[float]
    moved_by: float

    @property
    def incomplete(self) -> str | None:
        return self.trajectory.incomplete

    @property
    def interrupted(self) -> bool:
        return self.trajectory.interrupted


def state_values(model: GeneratedModel, x: np.ndarray) -> dict[str, float]:
    """The state x = [q; qd] by name: coordinates (names.q) and rates (names.qd)."""
    names = model.info["names"]
    return dict(zip([*names["q"], *names["qd"]], np.asarray(x).tolist(), strict=True))


def input_values(model: GeneratedModel, scenario: Scenario, t: float, x: np.ndarray) -> np.ndarray:
    """The inputs tau at time t (s) and state x = [q; qd] (0 for inputs not given)."""
    at = state_values(model, x)
    return np.array([scenario.inputs[n](t, at) if n in scenario.inputs else 0.0
                     for n in model.info["names"]["tau"]])  # fmt: skip


def _start(model: GeneratedModel, scenario: Scenario) -> tuple[list[float], np.ndarray]:
    """The parameter vector p and the initial state x0 = [q; qd] as the scenario gives them."""
    names = model.info["names"]
    p = [scenario.parameters.get(n, d) for n, d in zip(names["p"], model.parameter_defaults,
                                                       strict=True)]  # fmt: skip
    x0 = np.array([scenario.q0.get(n, 0.0) for n in names["q"]]
                  + [scenario.qd0.get(n, 0.0) for n in joint_names(model)])  # fmt: skip
    return p, x0


PROGRESS_AFTER = 3.0
"""Runs longer than this (wall-clock s) report their progress on stderr."""


def progress_printer(duration: float, every: float = 5.0) -> Callable[[float, int, float], None]:
    """A ``progress(t, steps, wall)`` for :func:`simulate`: one stderr line every ``every`` s."""
    last = [-math.inf]

    def report(t: float, steps: int, wall: float) -> None:
        if wall < PROGRESS_AFTER or wall - last[0] < every:
            return
        last[0] = wall
        print(f"simulate: t = {t:.6g} / {duration:g} s ({100 * t / duration:.3g} %), "
              f"{t / wall:.3g} s of model time per s, {steps} steps (Ctrl-C stops and "
              "writes what was computed)", file=sys.stderr, flush=True)  # fmt: skip

    return report


def run(model: GeneratedModel, scenario: Scenario, progress: bool = True) -> Run:
    """Make the initial state consistent, then integrate (soagen.runtime.model.simulate).

    Never raises for what happens while integrating: an early end (a NaN, a limit, an
    input that cannot be computed, Ctrl-C) is ``Run.incomplete`` with what was computed.
    ``progress``: report on stderr for runs longer than :data:`PROGRESS_AFTER` s.
    """
    p, x0 = _start(model, scenario)

    def u(t: float, x: np.ndarray) -> np.ndarray:
        return input_values(model, scenario, t, x)

    stop = None
    if scenario.stop is not None:
        condition = scenario.stop[1]

        def stop(t: float, x: np.ndarray) -> bool:
            return condition(t, state_values(model, x)) > 0

    limits = Limits(max_steps=scenario.max_steps, wall_seconds=scenario.time_limit)
    traj = simulate(model, x0, scenario.duration, u, p, rtol=scenario.rtol, atol=scenario.atol,
                    h_max=scenario.output_step, stop=stop,
                    t_out=OutputGrid(scenario.output_step, scenario.duration),
                    limits=limits,
                    progress=progress_printer(scenario.duration) if progress else None)  # fmt: skip
    return Run(model, scenario, traj, p, float(np.abs(traj.x[0] - x0).max()))


def euler_zyx(R: np.ndarray) -> tuple[float, float, float]:
    """(yaw, pitch, roll) of R = Rz(yaw) Ry(pitch) Rx(roll) (rad; pitch in [-pi/2, pi/2])."""
    pitch = float(np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)))
    return float(np.arctan2(R[1, 0], R[0, 0])), pitch, float(np.arctan2(R[2, 1], R[2, 2]))


def bodies(model: GeneratedModel) -> list[str]:
    """Every link (arm by arm, base to tip), then load0, load1, ...: the posed bodies."""
    links = [link for arm in model.info["arms"] for link in arm["links"]]
    n_loads = model.functions["kinematics"].size2_out("p_loads")
    return [*links, *(f"load{k}" for k in range(n_loads))]


def output_columns(model: GeneratedModel) -> list[str]:
    """Names of the CSV columns after t, in the order :func:`output_row` fills them."""
    F, names = model.functions, model.info["names"]
    cols = [
        *names["q"],
        *names["qd"],
        *(f"{n}_dd" for n in joint_names(model)),
        *names["tau"],
    ]
    for body in bodies(model):
        cols += [f"{body}_{c}" for c in ("x", "y", "z", "yaw", "pitch", "roll")]
    cols += ["E_kin", "E_pot", "E_total"]
    if "grasp_wrenches" in F:
        cols += [f"grasp{g}_{c}" for g in range(F["grasp_wrenches"].size2_out(0))
                 for c in ("tx", "ty", "tz", "fx", "fy", "fz")]  # fmt: skip
    if "pseudo_torques" in F:
        cols += [f"T_{n}" for n in names["pseudo"]]
    if "contact_forces" in F:
        wheels = [c.removesuffix("_contact_x") for c in names["contacts"][::2]]
        cols += [f"{w}_{c}" for w in wheels for c in ("longitudinal", "lateral", "normal")]
        cols += [f"contact_total_{c}" for c in ("x", "y", "z")]
    if "outputs" in F:
        cols += list(names["outputs"])
    return cols


def output_row(model: GeneratedModel, x: np.ndarray, u: list[float], p: list[float]) -> list[float]:
    """Every output at state x and input u: the values of :func:`output_columns`."""
    F = model.functions
    n = len(model.info["names"]["q"])
    q, qd = x[:n], x[n:]
    row = [*x, *F["fd"](q, qd, u, p).full().ravel(), *u]
    kin = F["kinematics"](q=q, qd=qd, p=p)
    for frames in ("links", "loads"):  # world pose of every body: origin, ZYX angles
        positions, rotations = kin[f"p_{frames}"].full(), kin[f"R_{frames}"].full()
        for k in range(positions.shape[1]):
            row += [*positions[:, k], *euler_zyx(rotations[:, 3 * k : 3 * k + 3])]
    e_kin, e_pot = (float(v) for v in F["energy"](q, qd, p))
    row += [e_kin, e_pot, e_kin + e_pot]
    if "grasp_wrenches" in F:
        row += list(F["grasp_wrenches"](q, qd, u, p).full().T.ravel())
    if "pseudo_torques" in F:
        row += list(F["pseudo_torques"](q, qd, u, p).full().ravel())
    if "contact_forces" in F:
        per_wheel, total = F["contact_forces"](q, qd, u, p)
        row += [*per_wheel.full().T.ravel(), *total.full().ravel()]
    if "outputs" in F:
        row += list(F["outputs"](q, qd, u, p).full().ravel())
    return row


def _derived(expr: Any, values: Mapping[str, float]) -> float:
    """A derived column's value; NaN where it has none (e.g. a division by zero)."""
    try:
        return _evaluate(expr, values)
    except (ArithmeticError, ValueError):
        return math.nan


def write_outputs(
    run_: Run, out_dir: Path, reraise_interrupt: bool = True
) -> tuple[Path, Path | None]:
    """``trajectory.csv`` with named columns (and ``trajectory.png`` when matplotlib is there).

    Columns: t, q, qd, qdd, inputs, the world pose of every link and load (origin, ZYX
    angles), energies, grasp wrenches, pseudo-joint torques, contact forces, the model's
    derived outputs, then the scenario's; NaN marks an indeterminate force. Rows are the
    scenario's output times (the integrator's continuous extension, the end of the run
    always the last row), every number written round-trip exact (``repr``). A run that
    ended early is written up to where it ended, the CSV's first line is
    ``# incomplete: <reason>`` and the plot's title says so. A run ended by Ctrl-C is
    written, then KeyboardInterrupt is raised again (``reraise_interrupt``), so that the
    command ends as interrupted (exit 130) with what was computed on disk.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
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
    for k, name in enumerate(header):  # continuous Euler angles
        if name in angles and len(table):
            finite = np.isfinite(table[:, k])
            table[finite, k] = np.unwrap(table[finite, k])
    derived = []
    for row in table:  # the scenario's columns, from the unwrapped ones
        values = dict(zip(header, row.tolist(), strict=True))
        for name, expr in run_.scenario.outputs.items():
            values[name] = _derived(expr, values)
        derived.append([values[name] for name in run_.scenario.outputs])
    header += list(run_.scenario.outputs)
    table = np.column_stack([table, np.array(derived).reshape(len(table), -1)])
    csv_path = out_dir / "trajectory.csv"
    with _replaced_at_the_end(csv_path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as fh:
        if run_.incomplete:
            fh.write(f"# incomplete: {_one_line(run_.incomplete)}\n")
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows([[repr(v) for v in row.tolist()] for row in table])
    panels = run_.scenario.plots
    title = f"INCOMPLETE: {run_.incomplete}" if run_.incomplete else None
    png = _plot(table, header, run_.model.info, out_dir / "trajectory.png", panels, title)
    if run_.interrupted and reraise_interrupt:
        print(f"soagen simulate: {run_.incomplete}; wrote {csv_path} up to there (marked "
              "incomplete)", file=sys.stderr, flush=True)  # fmt: skip
        raise KeyboardInterrupt
    return csv_path, png


@contextmanager
def _replaced_at_the_end(path: Path) -> Iterator[Path]:
    """A temporary name next to ``path``, renamed onto it when the block ends normally.

    A file is never half-written: an interruption leaves the previous one (or none), and
    the temporary file is removed.
    """
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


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


def _plot(
    rows: np.ndarray,
    header: list[str],
    info: Mapping[str, Any],
    path: Path,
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
    names = info["names"]

    def cols(pred: Callable[[str], bool]) -> list[str]:
        return [h for h in header[1:] if pred(h)]

    pose = cols(lambda h: h.startswith("load") and h[-2:] in ("_x", "_y", "_z", "aw", "ch"))
    forces = cols(lambda h: h.endswith(("_normal", "_longitudinal", "_lateral")))
    forces = forces or cols(lambda h: h.startswith("grasp") and h[-2:] in ("fx", "fy", "fz"))
    panels = [
        (pose or list(names["q"]), "pose (m, rad)"),
        (list(names["qd"]), "speeds qd (rad/s, m/s)"),
        (
            forces,
            "contact force (N)" if "contact_forces" in info["functions"] else "grasp force (N)",
        ),
        (["E_kin", "E_pot", "E_total"], "energy (J)"),
    ]
    layout = [{"x": "t", "y": c, "label": label} for c, label in panels if c]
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
    with _replaced_at_the_end(path) as tmp:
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
    if paths.get("csv") is not None:
        derived = [*run_.model.info["names"].get("outputs", []), *run_.scenario.outputs]
        lines += events(Path(paths["csv"]), derived)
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
