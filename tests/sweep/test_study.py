"""Study files: every problem is one located line ``file:line: key: problem (fix)``.

Table-driven: each bad study names the line and the words its report must hold; the
good ones parse into the variables, settings and metrics they say. The checks against
the model (names of parameters, coordinates, inputs, columns) run on the committed cart.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from soagen.runtime.model import load_model
from soagen.runtime.scenario_file import load_scenario
from soagen.sweep.study import StudyError, check_study, read_study
from tests.conftest import EXAMPLES, GENERATED

GOOD = """\
variables:
  a: {from: 0, to: 1, count: 3}
  b: {values: [1, 2]}
set:
  duration: 0.1
  parameters: {h: "0.2 + 0.1 * a"}
  initial: {q: {hub_left: "-0.1 * b"}}
  inputs:
    tau_hub_left: {table: [[0, 0], [1, "2 * a"]]}
    tau_hub_right: "a * sin(t) - 0.1 * hub_right_d"
metrics:
  heading: {final: load0_yaw}
  lift: {first_below: [left_normal, right_normal], value: 1e-6}
"""

BAD = [
    # (study text, line, words the report holds)
    ("variables: {a: {from: 0, to: 1, count: 2}}\n", 1, "no metrics"),
    (GOOD + "colour: red\n", 14, "unknown study key 'colour'"),
    (GOOD.replace("to: 1, count: 3", "to: 0, count: 3"), 2, "is empty"),
    (GOOD.replace("count: 3", "count: 0"), 2, "whole number in [1, 100000]"),
    (GOOD.replace("count: 3", "count: 2.5"), 2, "whole number"),
    (GOOD.replace("{from: 0, to: 1, count: 3}", "{from: 0, to: 1}"), 2, "needs the number"),
    (GOOD.replace("values: [1, 2]", "values: []"), 3, "list the values"),
    (GOOD.replace("b: {values", "t: {values"), 3, "cannot name a variable"),
    (GOOD.replace("b: {values", "sin: {values"), 3, "cannot name a variable"),
    (GOOD.replace("b: {values: [1, 2]}", "b: {values: [1], from: 0}"), 3, "has keys"),
    (GOOD.replace('"0.2 + 0.1 * a"', '"0.2 + c"'), 6, "unknown names ['c']"),
    (GOOD.replace('"0.2 + 0.1 * a"', '"0.2 +"'), 6, "parameters.h"),
    (GOOD.replace("duration: 0.1", "colour: 0.1"), 5, "cannot set 'colour'"),
    (GOOD.replace("initial: {q:", "initial: {x:"), 7, "initial has q and qd"),
    (GOOD.replace('[1, "2 * a"]', '[1, "2 * z"]'), 9, "unknown names ['z']"),
    (GOOD.replace('[1, "2 * a"]', "[1]"), 9, "table"),
    (GOOD.replace("{final: load0_yaw}", "{last: load0_yaw}"), 12, "give one of"),
    (GOOD.replace(", value: 1e-6", ""), 13, "first_below needs value"),
    (GOOD.replace("{final: load0_yaw}", "{final: load0_yaw, value: 1}"), 12, "takes no value"),
    (GOOD + "sampling: {random: 10}\n", 14, "needs a seed"),
    (GOOD + "sampling: {random: 10, seed: 1}\n", 2, "draws from a range"),
    (GOOD + "sampling: {sobol: 10, seed: 1}\n", 14, "has keys"),
    (GOOD + "trajectories: {first: 3}\n", 14, "{every: 50}"),
    (GOOD + "plots: [{heatmap: nope, x: a, y: b}]\n", 14, "unknown metric 'nope'"),
    (GOOD + "plots: [{heatmap: heading, x: a, y: a}]\n", 14, "the same variable"),
    (GOOD + "plots: [{heatmap: [heading], x: a, y: b}]\n", 14, "unknown metric ['heading']"),
    (GOOD + "plots: [{heatmap: heading, x: {a: 1}, y: b}]\n", 14, "unknown variable {'a': 1}"),
    (GOOD + "batch: 0\n", 14, "batch"),
    ("variables: [1, 2]\nmetrics: {m: {max: t}}\n", 1, "expected a mapping"),
    (
        "variables: {a: {from: 0, to: 1, count: 2}}\nmetrics: {m: {max: t}}\nset: {stop: 3}\n",
        3,
        "stop",
    ),
    ("- 1\n", None, "the study is a list"),
    ("a: [1, 2\n", 2, "not valid YAML"),
]


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_good_study_parses(tmp_path: Path) -> None:
    study = read_study(write(tmp_path, GOOD))
    assert [v.name for v in study.variables] == ["a", "b"]
    assert study.variables[0].grid() == (0.0, 0.5, 1.0)
    assert [s.path for s in study.settings] == [
        ("duration",), ("parameters", "h"), ("initial", "q", "hub_left"),
        ("inputs", "tau_hub_left"), ("inputs", "tau_hub_right"),
    ]  # fmt: skip
    assert study.settings[1].where == f"{tmp_path / 's.yaml'}:6"
    assert [(m.name, m.op, m.of, m.value) for m in study.metrics] == [
        ("heading", "final", ("load0_yaw",), 0.0),
        ("lift", "first_below", ("left_normal", "right_normal"), 1e-6),
    ]


@pytest.mark.parametrize(("text", "line", "words"), BAD, ids=[w for _, _, w in BAD])
def test_a_bad_study_is_one_located_line(
    tmp_path: Path, text: str, line: int | None, words: str
) -> None:
    path = write(tmp_path, text)
    with pytest.raises(StudyError) as info:
        read_study(path)
    report = str(info.value)
    assert "\n" not in report
    assert words in report, report
    where = f"{path}:{line}:" if line is not None else f"{path}:"
    assert report.startswith(where), report
    assert report.endswith(")"), report  # every report ends with its fix


MODEL_BAD = [
    (GOOD.replace("{h:", "{hh:"), 6, "unknown name 'hh'"),
    (GOOD.replace("{q: {hub_left:", "{q: {hub_lef:"), 7, "did you mean 'hub_left'"),
    (GOOD.replace("tau_hub_right:", "tau_hub_middle:"), 10, "unknown name 'tau_hub_middle'"),
    (GOOD.replace("hub_right_d", "hub_middle_d"), 10, "unknown names ['hub_middle_d']"),
    (GOOD.replace("{final: load0_yaw}", "{final: load0_yew}"), 12, "did you mean 'load0_yaw'"),
    (
        GOOD.replace("b: {values", "hub_left: {values").replace("0.1 * b", "0.1 * hub_left"),
        3,
        "is a state name",
    ),
]


@pytest.fixture(scope="module")
def cart():
    model = load_model(GENERATED / "two_wheeled_cart")
    return model, load_scenario(EXAMPLES / "scenarios" / "two_wheeled_cart_A.yaml", model)


def test_a_good_study_passes_the_model_check(tmp_path: Path, cart) -> None:
    check_study(read_study(write(tmp_path, GOOD)), *cart)


@pytest.mark.parametrize(("text", "line", "words"), MODEL_BAD, ids=[w for _, _, w in MODEL_BAD])
def test_names_are_checked_against_the_model(
    tmp_path: Path, cart, text: str, line: int, words: str
) -> None:
    path = write(tmp_path, text)
    with pytest.raises(StudyError) as info:
        check_study(read_study(path), *cart)
    report = str(info.value)
    assert words in report and report.startswith(f"{path}:{line}:"), report


def test_the_example_studies_parse() -> None:
    for path in sorted((EXAMPLES / "studies").glob("*.yaml")):
        assert read_study(path).metrics
