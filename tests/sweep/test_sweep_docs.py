"""docs/sweeps.md: every study example is read and checked against its model and scenario.

Each ```yaml block that is a study starts with ``# model: <generated model>, scenario:
<examples/scenarios file>``; the example studies in examples/studies are checked the same
way against the models their comments run them on, and every study key has a table row.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from soagen.runtime.model import load_model
from soagen.runtime.scenario_file import load_scenario
from soagen.sweep.cases import make_cases
from soagen.sweep.study import STUDY_KEYS, check_study, read_study
from tests.conftest import EXAMPLES, GENERATED, ROOT

TEXT = (ROOT / "docs" / "sweeps.md").read_text(encoding="utf-8")
BLOCKS = [m.group(1) for m in re.finditer(r"```yaml\n(.*?)```", TEXT, flags=re.DOTALL)]
HEADER = re.compile(r"# model: (\w+), scenario: ([\w.]+)")


def check(path: Path, model_name: str, scenario: str) -> int:
    study = read_study(path)
    model = load_model(GENERATED / model_name)
    check_study(study, model, load_scenario(EXAMPLES / "scenarios" / scenario, model))
    return len(make_cases(study, "docs"))


def test_the_page_has_study_examples_and_every_key() -> None:
    assert len(BLOCKS) >= 2 and all(HEADER.match(b) for b in BLOCKS)
    for key in STUDY_KEYS:
        assert f"| `{key}` |" in TEXT, key


@pytest.mark.parametrize("k", range(len(BLOCKS)))
def test_docs_example_is_a_valid_study(k: int, tmp_path: Path) -> None:
    header = HEADER.match(BLOCKS[k])
    assert header is not None
    path = tmp_path / "example.yaml"
    path.write_text(BLOCKS[k], encoding="utf-8")
    assert check(path, header.group(1), header.group(2)) > 1


@pytest.mark.parametrize(
    ("study", "model", "scenario", "cases"),
    [
        ("two_wheeled_cart_torques.yaml", "two_wheeled_cart", "two_wheeled_cart_A.yaml", 72),
        ("four_wheel_vehicle_rollover.yaml", "four_wheel_vehicle", "four_wheel_vehicle_V4.yaml",
         400),
    ],
)  # fmt: skip
def test_example_studies_fit_their_models(
    study: str, model: str, scenario: str, cases: int
) -> None:
    text = (EXAMPLES / "studies" / study).read_text(encoding="utf-8")
    assert f"examples/{model}.yaml" in text or model in text
    assert check(EXAMPLES / "studies" / study, model, scenario) == cases
