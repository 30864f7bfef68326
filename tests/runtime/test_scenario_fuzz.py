"""Property tests: mutated example scenarios give a clean ScenarioError or a run that ends.

Each scenario in examples/scenarios/ is loaded as plain data and mutated (keys deleted or
renamed, values replaced by wrong types, NaN, huge, zero, negative values, by expressions
that fail while running such as ``1/(t-t)``, ``sqrt(-1-t)``, ``10**(50*t)`` or a huge
feedback gain, by tables turning NaN), dumped back to YAML and then mutated as text.
Whatever comes out, :func:`~soagen.runtime.scenario_file.load_scenario` must either raise
one :class:`~soagen.runtime.scenario_file.ScenarioError` whose text is one line naming the
file, or give a
scenario that runs: the run (its duration cut to at most 0.05 s, 0.5 s of wall clock and
1500 steps, so nothing can hang) ends complete or with a one-line reason, and its CSV is
written (first line ``# incomplete: ...`` for an early end). Any other exception is a bug.
The four-wheel vehicle's scenarios are only loaded (its model is slow to evaluate).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tempfile
import time
from functools import cache
from pathlib import Path
from typing import Any

import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from soagen.runtime.model import GeneratedModel, load_model
from soagen.runtime.outputs import read_trajectory, write_outputs
from soagen.runtime.scenario import run
from soagen.runtime.scenario_file import ScenarioError, load_scenario
from tests.conftest import EXAMPLES, GENERATED

SCENARIOS = {
    p.name: p.read_text(encoding="utf-8") for p in sorted(EXAMPLES.glob("scenarios/*.yaml"))
}
MODELS = sorted((p.name for p in GENERATED.iterdir() if p.is_dir()), key=len, reverse=True)
MODEL_OF = {name: next(m for m in MODELS if name.startswith(f"{m}_")) for name in SCENARIOS}
"""A scenario's model: the longest generated model name its file name starts with."""
RUNNABLE = sorted(n for n in SCENARIOS if MODEL_OF[n] != "four_wheel_vehicle")

SPECIAL_VALUES: list[Any] = [
    None, True, False, 0, -1, 1, 10**20, 10**400, math.nan, math.inf, -math.inf, 1e300,
    -1e300, 1e13, -1.0, 0.0, 5e-324, 1e-20, 1e8, "", "abc", "t", "-t", "1/(t-t)",
    "sqrt(-1-t)", "10**(50*t)", "10.0**400", "(-1)**0.5", "exp(t)", "1/t", "sqrt(0.01 - t)",
    "1.0e6*link2", "1.0e6*left_upper", "-1.0e6*hub_left", "nope + 1", "sin", "t > 1", "[1]",
    ".nan", "-.00227", "1e-3", "x\x00y", "\ud800", "__import__('os')", "*x", "名前",
    {"table": [[0, 0], [0.01, math.nan]]}, {"table": [[0, 1], [0, 2]]}, {"table": []},
    {"table": [[0, 1e300], [0.02, -1e300]]}, {"table": "x"}, [1, 2], {"q": {}}, {"a": 1},
]  # fmt: skip
RUNTIME_FAILURES = [
    "sqrt(0.01 - t)", "10**(10000*t)", "1/(t - 0.02)", "1.0e6*{q}", "1.0e9*{q}**3",
    "-1.0e8*{qd}", {"table": [[0, 0], [0.01, 1], [0.02, math.nan]]}, "exp(1000*t)",
]  # fmt: skip
"""Input values that load (they are fine at t = 0) and may fail while running."""
KEYS = st.sampled_from(["duration", "output_step", "rtol", "atol", "max_steps", "time_limit",
                        "parameters", "initial", "q", "qd", "inputs", "stop", "outputs",
                        "plots", "table", "x", "y", "speed", "h", "link2"])  # fmt: skip


@st.composite
def scalars(draw: st.DrawFn) -> Any:
    """A YAML value, most often one of the nasty values of SPECIAL_VALUES."""
    kind = draw(st.integers(0, 9))
    if kind < 7:
        return copy.deepcopy(draw(st.sampled_from(SPECIAL_VALUES)))
    if kind == 7:
        return draw(st.floats(allow_nan=True, allow_infinity=True))
    if kind == 8:
        return draw(st.integers(min_value=-(10**6), max_value=10**6))
    return draw(st.text(max_size=10))


def _paths(node: Any, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [path]
    if isinstance(node, dict):
        for key, value in node.items():
            out += _paths(value, (*path, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            out += _paths(value, (*path, i))
    return out


def _get(node: Any, path: tuple[Any, ...]) -> Any:
    for p in path:
        node = node[p]
    return node


@st.composite
def mutated(draw: st.DrawFn, names: list[str], inputs_first: bool = False) -> tuple[str, str]:
    """(scenario name, mutated YAML text); ``inputs_first``: half start with an "input" op."""
    name = draw(st.sampled_from(names))
    data = yaml.safe_load(SCENARIOS[name])
    first = inputs_first and draw(st.booleans())
    for k in range(draw(st.integers(1, 3))):
        paths = _paths(data)
        path = draw(st.sampled_from(paths))
        op = draw(st.sampled_from(["leaf", "leaf", "leaf", "delete", "add", "rename", "input"]))
        op = "input" if first and k == 0 else op
        if op == "input" and isinstance(data, dict):
            names = model(MODEL_OF[name]).info["names"]
            if names["tau"]:
                value = copy.deepcopy(draw(st.sampled_from(RUNTIME_FAILURES)))
                if isinstance(value, str):
                    value = value.format(q=draw(st.sampled_from(names["q"])),
                                         qd=draw(st.sampled_from(names["qd"])))  # fmt: skip
                inputs = data.setdefault("inputs", {})
                if isinstance(inputs, dict):
                    inputs[draw(st.sampled_from(names["tau"]))] = value
            continue
        if not path:
            if op == "add" and isinstance(data, dict):
                data[draw(KEYS)] = draw(scalars())
            continue
        parent, key = _get(data, path[:-1]), path[-1]
        if op == "leaf":
            parent[key] = draw(scalars())
        elif op == "delete":
            del parent[key]
        elif op == "add" and isinstance(parent, dict):
            parent[draw(KEYS)] = draw(scalars())
        elif op == "rename" and isinstance(parent, dict):
            parent[draw(KEYS)] = parent.pop(key)
    try:
        text = yaml.dump(data, allow_unicode=True, sort_keys=False)
    except yaml.YAMLError:
        text = SCENARIOS[name]
    edit = draw(st.integers(0, 5))
    lines = text.splitlines()
    if edit == 0 and lines:  # delete a line
        del lines[draw(st.integers(0, len(lines) - 1))]
    elif edit == 1 and lines:  # cut the text
        lines = lines[: draw(st.integers(0, len(lines)))]
    return name, "\n".join(lines) + "\n"


@cache
def model(name: str) -> GeneratedModel:
    return load_model(GENERATED / name)


def _load(name: str, text: str, folder: Path):  # type: ignore[no-untyped-def]
    path = folder / "scenario.yaml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        return path, load_scenario(path, model(MODEL_OF[name]))
    except ScenarioError as exc:
        message = str(exc)
        event("refused: " + message.split(": ", 2)[-1][:30])
        assert "\n" not in message and message.startswith(str(path)), message
        return path, None


FUZZ = dict(
    deadline=None,
    database=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


@settings(max_examples=150, **FUZZ)
@given(mutated(sorted(SCENARIOS)))
def test_mutated_scenarios_load_or_give_one_line(case: tuple[str, str]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        _load(*case, Path(tmp))


@settings(max_examples=30, **FUZZ)
@given(mutated(RUNNABLE, inputs_first=True))
def test_mutated_scenarios_run_to_an_end(case: tuple[str, str]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        _, scenario = _load(*case, Path(tmp))
        if scenario is None:
            return
        scenario = dataclasses.replace(
            scenario,
            duration=min(scenario.duration, 0.05),
            output_step=min(scenario.output_step, 0.05),
            time_limit=0.5,
            max_steps=min(scenario.max_steps or 1500, 1500),
        )
        m = model(MODEL_OF[case[0]])
        start = time.perf_counter()
        result = run(m, scenario, progress=False)
        assert time.perf_counter() - start < 10  # limits of 0.5 s and 1500 steps hold
        reason = result.incomplete
        event("complete" if reason is None else "incomplete: " + reason.split(": ", 1)[-1][:40])
        assert reason is None or (reason and "\n" not in reason), reason
        if reason is None:
            assert result.trajectory.t_out[-1] == scenario.duration or result.trajectory.stopped
        csv_path, _ = write_outputs(result, Path(tmp) / "out")
        header, rows, noted = read_trajectory(csv_path)
        assert noted == reason and rows.shape[1] == len(header) and len(rows) >= 1
