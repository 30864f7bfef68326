"""A study file (YAML): the variables, how to sample them, what each case sets, what to keep.

docs/sweeps.md describes every key with an example. In short::

    variables:                                # the swept quantities, by a name of your own
      speed: {from: 10, to: 30, count: 21}    # grid values (linspace), or a range to sample
      mu: {values: [0.6, 0.8, 1.0]}           # listed values
    sampling: grid                  # or {random: 200, seed: 1}, {latin_hypercube: 200, seed: 1}
    set:                                      # scenario keys; numbers may use the variables
      duration: 3.0
      parameters: {bump: "0.01 * mu"}
      initial: {qd: {wheel_fl_spin: "speed / 0.3"}}
      inputs:
        tau_steer_fl: {table: [[0, 0], [0.5, "2000 * amplitude"]]}   # entries: the variables
        tau_drive_rl: "30 + 50 * (speed / 0.3 - wheel_rl_spin_d)"     # t, the state, the variables
    metrics:                                  # one column each in results.csv
      max_abs_LTR: {max_abs: LTR}
      lift_off: {first_below: [fl_normal, fr_normal], value: 1e-6}
    trajectories: [0, 10]                     # full CSVs of these cases (or {every: 50})
    plots:
      - {heatmap: max_abs_LTR, x: speed, y: amplitude, contour: 1.0}

:func:`read_study` checks the file on its own (types, ranges, expression syntax, which
names a value may use); :func:`check_study` then checks it against the model and the
base scenario (parameter, coordinate, input and column names). Every problem is one
line ``file:line: key: problem (fix)`` (:class:`StudyError`), the first in line order.
"""

from __future__ import annotations

import difflib
import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from soagen.model.expressions import (
    CONSTANTS,
    FUNCTIONS,
    ExpressionError,
    parse_expression,
)
from soagen.model.topology import TopologyError
from soagen.model.yaml_lines import load_yaml
from soagen.runtime.columns import joint_names, output_columns
from soagen.runtime.model import GeneratedModel
from soagen.runtime.scenario_file import LocatedDoc, Scenario, kind_of, one_line


class StudyError(ValueError):
    """A study that cannot be run; ``str()`` is the one-line report with its fix."""

    line: int | None = None
    """The line of the study file it is about (None: the file as a whole)."""


STUDY_KEYS = (
    "description",
    "variables",
    "sampling",
    "set",
    "metrics",
    "trajectories",
    "plots",
    "batch",
)
"""Every key of a study file (docs/sweeps.md)."""

SCALAR_SETTINGS = ("duration", "output_step", "rtol", "atol", "max_steps", "time_limit")
"""Scenario settings a study may set per case (numbers or expressions of the variables)."""

SET_KEYS = (*SCALAR_SETTINGS, "parameters", "initial", "inputs", "stop")
"""The scenario keys a study's ``set`` may hold."""

METRIC_OPS = ("max", "min", "max_abs", "final", "mean", "first_above", "first_below")
"""Reductions of a column over a run (``first_*``: the first time it crosses ``value``)."""

MAX_CASES = 1_000_000
"""Most cases a study may have (a grid's product, or a sample's size)."""

MAX_GRID_COUNT = 100_000
"""Most values of one variable's grid."""


@dataclass(frozen=True)
class Variable:
    """A swept quantity: listed ``values``, or a range [low, high] (``count`` grid values)."""

    name: str
    values: tuple[float, ...] | None = None
    low: float | None = None
    high: float | None = None
    count: int | None = None

    def grid(self) -> tuple[float, ...]:
        """The variable's grid values: the listed ones, or ``count`` evenly spaced in range."""
        if self.values is not None:
            return self.values
        assert self.low is not None and self.high is not None and self.count is not None
        if self.count == 1:
            return (self.low,)
        step = (self.high - self.low) / (self.count - 1)
        return tuple(
            self.high if k == self.count - 1 else self.low + k * step for k in range(self.count)
        )


@dataclass(frozen=True)
class Sampling:
    """How the cases are made: ``grid`` (every combination), ``random`` or ``latin_hypercube``."""

    method: str = "grid"
    count: int = 0
    seed: int = 0


@dataclass(frozen=True)
class Setting:
    """One scenario value a case sets: ``path`` in the scenario (e.g. ("inputs", "tau_x"))."""

    path: tuple[str, ...]
    spec: Any
    """A number, an expression text, or {"table": [[t, value], ...]} (inputs)."""
    where: str
    """``file:line`` of the value in the study file, for the reports of a failing case."""

    @property
    def label(self) -> str:
        return "set." + ".".join(self.path)


@dataclass(frozen=True)
class Metric:
    """A column of the results: ``op`` over the columns ``of`` (expressions of the CSV columns)."""

    name: str
    op: str
    of: tuple[str, ...]
    value: float = 0.0
    """The level of ``first_above`` / ``first_below``."""


@dataclass(frozen=True)
class Plot:
    """A heat map of ``metric`` over the variables ``x`` and ``y``, with contours at ``levels``."""

    metric: str
    x: str
    y: str
    levels: tuple[float, ...] = ()


@dataclass(frozen=True)
class Study:
    """A parsed study file (see the module's docstring and docs/sweeps.md)."""

    file: str
    variables: tuple[Variable, ...]
    sampling: Sampling
    settings: tuple[Setting, ...]
    metrics: tuple[Metric, ...]
    trajectories: frozenset[int] | int = frozenset()
    """Case indexes whose full trajectory is written, or N: every N-th case (0, N, 2N...)."""
    plots: tuple[Plot, ...] = ()
    batch: int | None = None
    """Cases per task (None: chosen by the runner)."""
    description: str = ""
    lines: dict[tuple[Any, ...], int] = field(default_factory=dict, compare=False)

    @property
    def name(self) -> str:
        """The study's name: its file name without the extension (the output files' prefix)."""
        stem = Path(self.file).stem
        return "".join(c if c.isalnum() or c in "-_" else "_" for c in stem) or "study"

    def definition(self) -> str:
        """What determines a case's result besides its values (hashed into the case keys)."""
        settings = [[list(s.path), s.spec] for s in self.settings]
        metrics = [[m.name, m.op, list(m.of), m.value.hex()] for m in self.metrics]
        return repr((settings, metrics))

    def wants_trajectory(self, index: int) -> bool:
        """True if case ``index``'s full trajectory is to be written."""
        if isinstance(self.trajectories, int):
            return index % self.trajectories == 0
        return index in self.trajectories


_Doc = LocatedDoc[StudyError]


def _number(doc: _Doc, path: tuple[Any, ...], value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise doc.error(path, f"expected a number, got {kind_of(value)}", "write a number")
    out = float(value)
    if not math.isfinite(out):
        raise doc.error(path, f"{value!r} is not finite", "write a finite number")
    return out


def _whole(doc: _Doc, path: tuple[Any, ...], value: Any, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise doc.error(
            path,
            f"expected a whole number in [{low}, {high}], got {kind_of(value)}",
            f"write a whole number from {low} to {high}",
        )
    return int(value)


def _mapping(doc: _Doc, path: tuple[Any, ...], value: Any, what: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise doc.error(path, f"expected a mapping, got {kind_of(value)}", f"write {what}")
    return value


def read_study(path: str | Path) -> Study:
    """Read and check a study file on its own (names of the model come in :func:`check_study`).

    Raises :class:`StudyError` (one line, the first problem in line order).
    """
    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise StudyError(
            one_line(f"{file}: cannot read the study: {exc} (check the path)")
        ) from None
    try:
        data, located = load_yaml(text, file) if text.strip() else ({}, None)
    except TopologyError as exc:
        raise StudyError(str(exc).replace("a topology file", "a study file")) from None
    doc = _Doc(file, located, StudyError)
    if not isinstance(data, dict):
        raise doc.error((), f"the study is {kind_of(data)}", "write a mapping of keys: values")
    errors: list[StudyError] = []

    def attempt(check: Any, default: Any) -> Any:
        try:
            return check()
        except StudyError as exc:
            errors.append(exc)
            return default

    attempt(lambda: _check_keys(data, doc), None)
    variables = attempt(lambda: _variables(data, doc), ())
    sampling = attempt(lambda: _sampling(data, doc, variables), Sampling())
    names = frozenset(v.name for v in variables)
    settings = attempt(lambda: _settings(data.get("set"), doc, names), ())
    metrics = attempt(lambda: _metrics(data.get("metrics"), doc), ())
    trajectories = attempt(lambda: _trajectories(data.get("trajectories"), doc), frozenset())
    plots = attempt(lambda: _plots(data.get("plots"), doc, names, metrics), ())
    batch = None
    if data.get("batch") is not None:
        batch = attempt(lambda: _whole(doc, ("batch",), data["batch"], 1, MAX_CASES), None)
    description = data.get("description")
    if description is not None and not isinstance(description, str):
        errors.append(doc.error(("description",), f"got {kind_of(description)}", "write text"))
    if errors:
        raise min(errors, key=lambda e: e.line or 0)
    return Study(
        file,
        variables,
        sampling,
        settings,
        metrics,
        trajectories,
        plots,
        batch,
        description or "",
        dict(located.lines) if located is not None else {},
    )


def _check_keys(data: dict[str, Any], doc: _Doc) -> None:
    for key in data:
        if key not in STUDY_KEYS:
            close = difflib.get_close_matches(str(key), STUDY_KEYS, n=1)
            raise doc.error(
                (key,),
                f"unknown study key {key!r}",
                (f"did you mean {close[0]!r}? " if close else "")
                + f"allowed: {', '.join(STUDY_KEYS)}",
            )
    for key in ("variables", "metrics"):
        if not data.get(key):
            raise doc.error((), f"the study has no {key}", f"add `{key}:` (docs/sweeps.md)")


def _variable_name(doc: _Doc, path: tuple[Any, ...], name: str) -> None:
    if not name.isidentifier() or name == "t" or name in FUNCTIONS or name in CONSTANTS:
        raise doc.error(
            path,
            f"{name!r} cannot name a variable",
            "use a plain name other than t, pi and the functions",
        )


def _variables(data: dict[str, Any], doc: _Doc) -> tuple[Variable, ...]:
    out = []
    spec = _mapping(doc, ("variables",), data.get("variables"), "{name: {from: a, to: b, ...}}")
    for name, value in spec.items():
        path = ("variables", name)
        _variable_name(doc, path, name)
        value = _mapping(doc, path, value, "{from: a, to: b, count: n} or {values: [...]}")
        extra = sorted(set(value) - {"from", "to", "count", "values"})
        if extra or ("values" in value) == ("from" in value or "to" in value):
            raise doc.error(
                path,
                f"has keys {sorted(value)}",
                "give {from: a, to: b} (and count: n for a grid) or {values: [...]}",
            )
        if "values" in value:
            listed = value["values"]
            if not isinstance(listed, list) or not listed:
                raise doc.error((*path, "values"), f"got {kind_of(listed)}", "list the values")
            if len(listed) > MAX_GRID_COUNT:
                raise doc.error(
                    (*path, "values"),
                    f"lists {len(listed)} values",
                    f"list at most {MAX_GRID_COUNT}",
                )
            numbers = tuple(_number(doc, (*path, "values", k), v) for k, v in enumerate(listed))
            out.append(Variable(name, values=numbers))
            continue
        if "from" not in value or "to" not in value:
            raise doc.error(path, "a range needs both from and to", "give {from: a, to: b}")
        low, high = (
            _number(doc, (*path, "from"), value["from"]),
            _number(doc, (*path, "to"), value["to"]),
        )
        if not low < high:
            raise doc.error(
                (*path, "to"), f"the range [{low:g}, {high:g}] is empty", "give from < to"
            )
        count = None
        if "count" in value:
            count = _whole(doc, (*path, "count"), value["count"], 1, MAX_GRID_COUNT)
        out.append(Variable(name, low=low, high=high, count=count))
    return tuple(out)


def _sampling(data: dict[str, Any], doc: _Doc, variables: tuple[Variable, ...]) -> Sampling:
    spec = data.get("sampling", "grid")
    path = ("sampling",)
    fix = "write grid, {random: N, seed: S} or {latin_hypercube: N, seed: S}"
    if spec == "grid":
        for v in variables:
            if v.values is None and v.count is None:
                raise doc.error(
                    ("variables", v.name),
                    "a grid needs the number of values",
                    "add count: n (or sample the range: sampling: {random: N})",
                )
        cases = math.prod(len(v.grid()) for v in variables)
        if cases > MAX_CASES:
            raise doc.error(path, f"the grid has {cases} cases", f"at most {MAX_CASES}")
        return Sampling()
    if not isinstance(spec, dict):
        raise doc.error(path, f"got {kind_of(spec)}", fix)
    methods = [k for k in spec if k in ("random", "latin_hypercube")]
    extra = sorted(set(spec) - {"random", "latin_hypercube", "seed"})
    if len(methods) != 1 or extra:
        raise doc.error(path, f"has keys {sorted(spec)}", fix)
    method = methods[0]
    count = _whole(doc, (*path, method), spec[method], 1, MAX_CASES)
    if "seed" not in spec:
        raise doc.error(
            path,
            "a sample needs a seed (the cases must be reproducible)",
            "add seed: 1 (any whole number >= 0)",
        )
    seed = _whole(doc, (*path, "seed"), spec["seed"], 0, 2**63 - 1)
    for v in variables:
        if v.values is not None or v.count is not None:
            raise doc.error(
                ("variables", v.name),
                f"{method} sampling draws from a range",
                "give the variable {from: a, to: b} without count or values",
            )
    return Sampling(method, count, seed)


def _expression(doc: _Doc, path: tuple[Any, ...], text: str, known: frozenset[str] | None) -> Any:
    """Parse ``text``; with ``known``, every name it uses must be among them."""
    try:
        expr = parse_expression(text)
    except ExpressionError as exc:
        raise doc.error(path, str(exc), "write an expression") from None
    if known is not None:
        unknown = sorted(expr.names - known)
        if unknown:
            raise doc.error(
                path,
                f"uses unknown names {unknown}",
                f"this value may use: {', '.join(sorted(known)) or 'numbers only'}",
            )
    return expr


def _scalar(doc: _Doc, path: tuple[Any, ...], value: Any, variables: frozenset[str]) -> Any:
    """A number, or an expression of the variables (kept as its text)."""
    if isinstance(value, str):
        _expression(doc, path, value, variables)
        return value
    return _number(doc, path, value)


def _settings(spec: Any, doc: _Doc, variables: frozenset[str]) -> tuple[Setting, ...]:
    if spec is None:
        return ()
    spec = _mapping(doc, ("set",), spec, "scenario keys: values (docs/sweeps.md)")
    out = []

    def add(path: tuple[str, ...], value: Any) -> None:
        out.append(Setting(path, value, doc.where(("set", *path))))

    for key, value in spec.items():
        path = ("set", key)
        if key not in SET_KEYS:
            close = difflib.get_close_matches(str(key), SET_KEYS, n=1)
            raise doc.error(
                path,
                f"a study cannot set {key!r}",
                (f"did you mean {close[0]!r}? " if close else "")
                + f"it may set {', '.join(SET_KEYS)}",
            )
        if key in SCALAR_SETTINGS:
            add((key,), _scalar(doc, path, value, variables))
        elif key == "parameters":
            for name, v in _mapping(doc, path, value, "{name: value}").items():
                add((key, name), _scalar(doc, (*path, name), v, variables))
        elif key == "initial":
            for part, values in _mapping(doc, path, value, "{q: {...}, qd: {...}}").items():
                if part not in ("q", "qd"):
                    raise doc.error((*path, part), f"unknown key {part!r}", "initial has q and qd")
                for name, v in _mapping(doc, (*path, part), values, "{name: value}").items():
                    add((key, part, name), _scalar(doc, (*path, part, name), v, variables))
        elif key == "inputs":
            for name, v in _mapping(doc, path, value, "{input: value}").items():
                add((key, name), _input_spec(doc, (*path, name), v, variables))
        else:  # stop
            if not isinstance(value, str):
                raise doc.error(
                    path, f"got {kind_of(value)}", "write an expression of t and the state"
                )
            _expression(doc, path, value, None)
            add((key,), value)
    return tuple(out)


def _input_spec(doc: _Doc, path: tuple[Any, ...], value: Any, variables: frozenset[str]) -> Any:
    """An input: a number, an expression (t, state, variables), or a table of them."""
    if isinstance(value, str):
        _expression(doc, path, value, None)  # names checked against the model later
        return value
    if isinstance(value, dict):
        rows = value.get("table") if set(value) == {"table"} else None
        if (
            not isinstance(rows, list)
            or not rows
            or not all(isinstance(r, list) and len(r) == 2 for r in rows)
        ):
            raise doc.error(
                path,
                "must be {table: [[t, value], ...]}",
                'write table: [[0, 0], [1, "2 * amplitude"], ...]',
            )
        return {
            "table": [
                [_scalar(doc, (*path, "table", i, j), v, variables) for j, v in enumerate(r)]
                for i, r in enumerate(rows)
            ]
        }
    return _number(doc, path, value)


def _columns(doc: _Doc, path: tuple[Any, ...], value: Any) -> tuple[str, ...]:
    items = value if isinstance(value, list) else [value]
    if not items:
        raise doc.error(path, "lists no column", "name a column or an expression of columns")
    out = []
    for k, item in enumerate(items):
        where = (*path, k) if isinstance(value, list) else path
        if not isinstance(item, str):
            raise doc.error(where, f"got {kind_of(item)}", "name a column or write an expression")
        _expression(doc, where, item, None)
        out.append(item)
    return tuple(out)


def _metrics(spec: Any, doc: _Doc) -> tuple[Metric, ...]:
    out = []
    for name, value in _mapping(doc, ("metrics",), spec, "{name: {max_abs: column}}").items():
        path = ("metrics", name)
        if not name.isidentifier():
            raise doc.error(path, f"{name!r} cannot name a metric", "use a plain name")
        value = _mapping(doc, path, value, "{max_abs: LTR} or {first_below: col, value: v}")
        ops = [k for k in value if k in METRIC_OPS]
        extra = sorted(set(value) - set(METRIC_OPS) - {"value"})
        if len(ops) != 1 or extra:
            raise doc.error(
                path,
                f"has keys {sorted(value)}",
                f"give one of {', '.join(METRIC_OPS)} (and value: for first_*)",
            )
        op = ops[0]
        if ("value" in value) != op.startswith("first_"):
            raise doc.error(
                path,
                f"{op} {'needs' if op.startswith('first_') else 'takes no'} value",
                "value: is the level that first_above / first_below look for",
            )
        level = _number(doc, (*path, "value"), value["value"]) if "value" in value else 0.0
        out.append(Metric(str(name), op, _columns(doc, (*path, op), value[op]), level))
    return tuple(out)


def _trajectories(spec: Any, doc: _Doc) -> frozenset[int] | int:
    path = ("trajectories",)
    if spec is None:
        return frozenset()
    if isinstance(spec, dict) and set(spec) == {"every"}:
        return _whole(doc, (*path, "every"), spec["every"], 1, MAX_CASES)
    if isinstance(spec, list):
        return frozenset(_whole(doc, (*path, k), v, 0, MAX_CASES) for k, v in enumerate(spec))
    raise doc.error(path, f"got {kind_of(spec)}", "list case indexes [0, 5] or write {every: 50}")


def _plots(
    spec: Any, doc: _Doc, variables: frozenset[str], metrics: tuple[Metric, ...]
) -> tuple[Plot, ...]:
    if spec is None:
        return ()
    if not isinstance(spec, list):
        raise doc.error(("plots",), f"got {kind_of(spec)}", "list the plots")
    out, names = [], {m.name for m in metrics}
    for k, plot in enumerate(spec):
        path = ("plots", k)
        plot = _mapping(doc, path, plot, "{heatmap: metric, x: variable, y: variable}")
        if set(plot) - {"heatmap", "x", "y", "contour"} or not {"heatmap", "x", "y"} <= set(plot):
            raise doc.error(
                path,
                f"has keys {sorted(plot)}",
                "write {heatmap: metric, x: variable, y: variable, contour: level}",
            )
        if not isinstance(plot["heatmap"], str) or plot["heatmap"] not in names:
            raise doc.error(
                (*path, "heatmap"),
                f"unknown metric {plot['heatmap']!r}",
                f"metrics: {', '.join(sorted(names))}",
            )
        for axis in ("x", "y"):
            if not isinstance(plot[axis], str) or plot[axis] not in variables:
                raise doc.error(
                    (*path, axis),
                    f"unknown variable {plot[axis]!r}",
                    f"variables: {', '.join(sorted(variables))}",
                )
        if plot["x"] == plot["y"]:
            raise doc.error((*path, "y"), "x and y are the same variable", "give two variables")
        levels = plot.get("contour", [])
        levels = levels if isinstance(levels, list) else [levels]
        contour = tuple(_number(doc, (*path, "contour"), v) for v in levels)
        out.append(Plot(str(plot["heatmap"]), str(plot["x"]), str(plot["y"]), contour))
    return tuple(out)


def check_study(study: Study, model: GeneratedModel, scenario: Scenario) -> None:
    """Check the study's names against the model and the base scenario (:class:`StudyError`).

    Parameters (model.json names.p), coordinates (names.q), rates (joint names),
    inputs (names.tau); input and stop expressions may use t, names.q, names.qd and the
    variables; metrics name the run's CSV columns (or expressions of them).
    """
    doc = _Doc(study.file, _Lines(study.lines), StudyError)
    names = model.info["names"]
    variables = frozenset(v.name for v in study.variables)
    state = frozenset(names["q"]) | frozenset(names["qd"])
    for v in study.variables:
        if v.name in state:
            raise doc.error(
                ("variables", v.name),
                f"{v.name!r} is a state name of the model",
                "rename the variable",
            )
    known = {
        "parameters": list(names["p"]),
        "q": list(names["q"]),
        "qd": joint_names(model),
        "inputs": list(names["tau"]),
    }
    for s in study.settings:
        group = s.path[1] if s.path[0] == "initial" else s.path[0]
        if group in known and s.path[-1] not in known[group]:
            close = difflib.get_close_matches(s.path[-1], known[group], n=1)
            raise doc.error(
                ("set", *s.path),
                f"unknown name {s.path[-1]!r}",
                (f"did you mean {close[0]!r}? " if close else "")
                + f"known: {', '.join(known[group]) or 'none'}",
            )
        if s.path[0] in ("inputs", "stop") and isinstance(s.spec, str):
            _expression(doc, ("set", *s.path), s.spec, state | variables | {"t"})
    columns = frozenset({"t", *output_columns(model), *scenario.outputs})
    for m in study.metrics:
        for k, text in enumerate(m.of):
            path = ("metrics", m.name, m.op, *((k,) if len(m.of) > 1 else ()))
            expr = _expression(doc, path, text, None)
            unknown = sorted(expr.names - columns)
            if unknown:
                close = difflib.get_close_matches(unknown[0], sorted(columns), n=1)
                raise doc.error(
                    path,
                    f"uses unknown columns {unknown}",
                    (f"did you mean {close[0]!r}? " if close else "")
                    + "use the run's CSV columns and the scenario's outputs",
                )


class _Lines:
    """The saved line index of a study file, with the interface of the YAML loader's."""

    def __init__(self, lines: dict[tuple[Any, ...], int]) -> None:
        self.lines = lines

    def line(self, path: tuple[Any, ...]) -> int | None:
        path = tuple(path)
        while path not in self.lines and path:
            path = path[:-1]
        return self.lines.get(path)


def file_digest(path: str | Path) -> str:
    """sha256 of a file's bytes (hex)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
