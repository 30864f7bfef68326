"""docs/scenarios.md: every example loads and runs on its model; every key is described.

Each ```yaml block of the page starts with ``# model: <generated model>``; it is loaded
with :func:`soagen.runtime.scenario_file.load_scenario` against ``generated/<model>`` and run to its
end (complete: none of the examples ends early). The page's error lines are the real
messages, and every key the loader accepts has a row in its table.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from soagen.runtime.model import load_model
from soagen.runtime.scenario import run
from soagen.runtime.scenario_file import SCENARIO_KEYS, ScenarioError, load_scenario
from tests.conftest import GENERATED, ROOT

DOCS = ROOT / "docs" / "scenarios.md"
TEXT = DOCS.read_text(encoding="utf-8")
BLOCKS = [
    (TEXT.count("\n", 0, m.start()) + 2, m.group(1))
    for m in re.finditer(r"```yaml\n(.*?)```", TEXT, flags=re.DOTALL)
]


def test_docs_have_an_example_per_feature() -> None:
    assert len(BLOCKS) >= 7
    used = set()
    for _, block in BLOCKS:
        used |= set(re.findall(r"^([a-z_]+):", block, flags=re.MULTILINE))
    assert used >= set(SCENARIO_KEYS)


@pytest.mark.parametrize(("line", "block"), BLOCKS, ids=[str(line) for line, _ in BLOCKS])
def test_docs_example_loads_and_runs(line: int, block: str, tmp_path: Path) -> None:
    first = block.splitlines()[0]
    assert first.startswith("# model: "), f"docs/scenarios.md:{line} names no model"
    model = load_model(GENERATED / first.removeprefix("# model: ").strip())
    path = tmp_path / "example.yaml"
    path.write_text(block)
    scenario = load_scenario(path, model)
    result = run(model, scenario, progress=False)
    assert result.incomplete is None, result.incomplete
    t = result.trajectory.t_out
    if scenario.stop is None:
        assert t[-1] == scenario.duration
    else:  # the example's condition is met within the duration
        assert result.trajectory.stopped and t[-1] < scenario.duration
    if scenario.output_step == 0.007:  # the example of the end row
        assert t[-2:].tolist() == [0.994, 1.0] and np.all(np.diff(t[:-1]) > 0.00699)


def test_docs_describe_every_key() -> None:
    table = TEXT.split("## Keys", 1)[1].split("\n## ", 1)[0]
    for key in SCENARIO_KEYS:
        assert f"| `{key}` |" in table, f"docs/scenarios.md does not describe {key!r}"


@pytest.mark.parametrize(
    "text",
    ["duration: 1\nrtol: 0", "initial: {q: {upper: abc}}", "inputs: {tau_upper: '1/(t-t)'}"],
)
def test_docs_error_lines_are_real(text: str, tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, load_model(GENERATED / "double_pendulum"))
    message = str(info.value).replace(str(path), "s.yaml")
    assert f"    {message}\n" in TEXT, message
