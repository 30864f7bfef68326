"""A scenario file (YAML): read, check each key, and turn it into a :class:`Scenario`.

The format is documented key by key in docs/scenarios.md. Every problem is one line at
its place in the file (``file:line: key: problem (fix)``), the first in line order;
inputs, stop conditions and derived columns are expressions over t (s), the state and
the model's parameters, checked by evaluating them once at the initial state.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, TypeVar

import numpy as np

from soagen.model.expressions import MATH_FUNCTIONS, ExpressionError, parse_expression, show
from soagen.model.parse import check_parameter_values
from soagen.model.topology import Topology, TopologyError
from soagen.model.yaml_lines import load_yaml
from soagen.runtime.columns import joint_names, output_columns, state_values
from soagen.runtime.integrate import IntegrationStop, OutputGrid
from soagen.runtime.model import GeneratedModel

InputFunction = Callable[[float, Mapping[str, float]], float]
"""An input's value at time t (s) and state (coordinate and rate names -> values)."""


class ScenarioError(ValueError):
    """A scenario that cannot be run; ``str()`` is the one-line report with its fix."""

    line: int | None = None
    """The line of the scenario file it is about (None: the file as a whole)."""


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
    """Most integrator steps (None: the runtime's default, see soagen.runtime.integrate.Limits)."""
    time_limit: float | None = None
    """Most wall-clock seconds for the integration (None: no limit)."""
    file: str = "<scenario>"

    def output_times(self) -> np.ndarray:
        """0, output_step, 2 output_step, ... (s), and ``duration`` always the last row."""
        return OutputGrid(self.output_step, self.duration).array()


LocatedError = TypeVar("LocatedError", bound=ValueError)


class LocatedDoc(Generic[LocatedError]):
    """Error reports located in one YAML file: ``file:line: key: problem (fix)``.

    ``located`` answers ``line(path)`` for a key path (None: no lines known); the errors
    are ``error_type`` with the line as their ``line`` attribute.
    """

    def __init__(self, file: str, located: Any, error_type: type[LocatedError]) -> None:
        self.file, self.located, self.error_type = file, located, error_type

    def line(self, path: tuple[Any, ...]) -> int | None:
        return self.located.line(path) if self.located is not None else None

    def where(self, path: tuple[Any, ...]) -> str:
        line = self.line(path)
        return f"{self.file}:{line}" if line else self.file

    def error(self, path: tuple[Any, ...], problem: str, fix: str) -> LocatedError:
        key = ".".join(str(k) for k in path)
        error = self.error_type(
            one_line(f"{self.where(path)}: {key + ': ' if key else ''}{problem} ({fix})")
        )
        error.line = self.line(path)  # type: ignore[attr-defined]
        return error


_Doc = LocatedDoc[ScenarioError]


def one_line(text: str) -> str:
    """``text`` on one line (newlines as spaces): every report is one line."""
    return " ".join(str(text).split("\n"))


def kind_of(value: Any) -> str:
    """What a YAML value is, for a message: "the number 3", "a list", ..."""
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
        raise doc.error(path, f"expected a number, got {kind_of(value)}", "write a number")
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
        raise doc.error(path, f"expected a mapping, got {kind_of(value)}", f"write {what}")
    return value


def evaluate_expression(expr: Any, env: Mapping[str, float]) -> float:
    """A scenario expression's real value; ValueError/ArithmeticError when it has none."""
    try:
        value = expr.evaluate(env, MATH_FUNCTIONS)
    except TypeError as exc:
        raise ValueError("the result is not a real number") from exc
    if isinstance(value, complex):
        raise ValueError("the result is not a real number")
    return float(value)


def expression_input(
    expr: Any,
    spec: str,
    failure: Callable[[str], IntegrationStop],
    fixed: Mapping[str, float] | None = None,
) -> InputFunction:
    """The input (t, x) -> value of a parsed expression, with ``fixed`` names substituted.

    A value that cannot be computed (division by zero, a math domain error, an overflow)
    or is not finite raises ``failure(problem)``, the problem naming ``spec`` and t.
    """
    constants = dict(fixed or {})

    def value(t: float, x: Mapping[str, float]) -> float:
        try:
            out = evaluate_expression(expr, {**x, **constants, "t": t})
        except (ArithmeticError, ValueError) as exc:
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise failure(f"{show(spec)} cannot be computed at t = {t:.9g} s: {reason}") from None
        if not math.isfinite(out):
            raise failure(f"{show(spec)} is {out} at t = {t:.9g} s")
        return out

    return value


def _input_function(
    doc: _Doc, path: tuple[Any, ...], spec: Any, state: frozenset[str]
) -> InputFunction:
    """A function of (t, x) from a scenario value; ``path`` locates it in errors.

    While running, a value that cannot be computed (division by zero, a math domain
    error, an overflow, NaN) raises :class:`soagen.runtime.integrate.IntegrationStop` naming the
    file, the key and the time.
    """
    label = ".".join(map(str, path))
    where = doc.where(path)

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

        return expression_input(expr, spec, _failure)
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
        f"got {kind_of(spec)}",
        "give a number, an expression of t, or {table: [[t, value], ...]}",
    )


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
            one_line(f"{file}: cannot read the scenario: {exc} (check the path)")
        ) from None
    if not text.strip():
        return {}, _Doc(file, None, ScenarioError)
    try:
        data, located = load_yaml(text, file)
    except TopologyError as exc:  # YAML syntax, tags, nesting: the topology loader's words
        raise ScenarioError(str(exc).replace("a topology file", "a scenario file")) from None
    return data, _Doc(file, located, ScenarioError)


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
        raise doc.error((), f"the scenario is {kind_of(data)}", "write a mapping of keys: values")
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
            raise doc.error(("max_steps",), f"got {kind_of(value)}", "give a whole number >= 1")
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
        raise doc.error(("stop",), f"got {kind_of(data['stop'])}",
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
        raise doc.error(("outputs",), f"got {kind_of(spec)}",
                        "map names to expressions of the columns")  # fmt: skip
    known, out = {"t", *columns}, {}
    for name, text in spec.items():
        path = ("outputs", name)
        if name in known:
            raise doc.error(path, f"output {name!r} is already a column", "rename it")
        if isinstance(text, bool) or not isinstance(text, str | int | float):
            raise doc.error(path, f"got {kind_of(text)}", "write an expression of the columns")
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
