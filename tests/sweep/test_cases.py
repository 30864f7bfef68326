"""Case generation: the same study gives the same cases and keys; samples fill their ranges.

Latin hypercube samples are checked for their defining property (every variable's range
cut into N equal strata holds exactly one case in each), random ones against their range
and seed, grids against itertools.product order; keys follow the values and the context.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from soagen.sweep.cases import case_key, make_cases
from soagen.sweep.study import read_study


def study(tmp_path: Path, variables: str, sampling: str = "grid"):
    path = tmp_path / "s.yaml"
    path.write_text(f"variables: {variables}\nsampling: {sampling}\nmetrics: {{m: {{max: t}}}}\n")
    return read_study(path)


def test_grid_is_every_combination_first_variable_slowest(tmp_path: Path) -> None:
    s = study(tmp_path, "{a: {from: 0, to: 1, count: 3}, b: {values: [5, 7]}}")
    cases = make_cases(s, "ctx")
    assert [(c.values["a"], c.values["b"]) for c in cases] == [
        (0.0, 5.0), (0.0, 7.0), (0.5, 5.0), (0.5, 7.0), (1.0, 5.0), (1.0, 7.0),
    ]  # fmt: skip
    assert [c.index for c in cases] == list(range(6))
    assert len({c.key for c in cases}) == 6


def test_grid_ends_exactly_on_the_range(tmp_path: Path) -> None:
    s = study(tmp_path, "{a: {from: 0.02, to: 0.2, count: 20}}")
    values = [c.values["a"] for c in make_cases(s, "ctx")]
    assert values[0] == 0.02 and values[-1] == 0.2 and len(values) == 20
    assert np.all(np.diff(values) > 0)


def test_samples_are_reproducible_and_follow_the_seed(tmp_path: Path) -> None:
    for method in ("random", "latin_hypercube"):
        spec = "{a: {from: -1, to: 3}, b: {from: 10, to: 20}}"
        one = make_cases(study(tmp_path, spec, f"{{{method}: 50, seed: 7}}"), "ctx")
        two = make_cases(study(tmp_path, spec, f"{{{method}: 50, seed: 7}}"), "ctx")
        other = make_cases(study(tmp_path, spec, f"{{{method}: 50, seed: 8}}"), "ctx")
        assert [c.values for c in one] == [c.values for c in two]
        assert [c.key for c in one] == [c.key for c in two]
        assert [c.values for c in one] != [c.values for c in other]
        a = np.array([c.values["a"] for c in one])
        b = np.array([c.values["b"] for c in one])
        assert a.min() >= -1 and a.max() < 3 and b.min() >= 10 and b.max() < 20


def test_latin_hypercube_puts_one_case_in_every_stratum(tmp_path: Path) -> None:
    n = 40
    cases = make_cases(
        study(tmp_path, "{a: {from: 0, to: 2}, b: {from: 5, to: 6}}",
              f"{{latin_hypercube: {n}, seed: 3}}"), "ctx",
    )  # fmt: skip
    for name, low, high in (("a", 0.0, 2.0), ("b", 5.0, 6.0)):
        strata = np.floor((np.array([c.values[name] for c in cases]) - low) / (high - low) * n)
        assert sorted(strata.astype(int).tolist()) == list(range(n))
    # plain random sampling of the same size leaves strata empty (why the hypercube exists)
    plain = make_cases(
        study(tmp_path, "{a: {from: 0, to: 2}, b: {from: 5, to: 6}}", f"{{random: {n}, seed: 3}}"),
        "ctx",
    )
    strata = np.floor(np.array([c.values["a"] for c in plain]) / 2 * n).astype(int)
    assert len(set(strata.tolist())) < n


def test_keys_follow_values_and_context() -> None:
    assert case_key("ctx", {"a": 0.1}) == case_key("ctx", {"a": 0.1})
    assert case_key("ctx", {"a": 0.1}) != case_key("ctx", {"a": 0.1 + 2**-55})
    assert case_key("ctx", {"a": 0.1}) != case_key("other model", {"a": 0.1})
    assert case_key("ctx", {"a": 1.0, "b": 2.0}) == case_key("ctx", {"b": 2.0, "a": 1.0})


def test_keys_follow_the_study_settings(tmp_path: Path) -> None:
    base = "variables: {a: {values: [1]}}\nmetrics: {m: {max: t}}\n"
    (tmp_path / "one.yaml").write_text(base + "set: {duration: 1}\n")
    (tmp_path / "two.yaml").write_text(base + "set: {duration: 2}\n")
    one = make_cases(read_study(tmp_path / "one.yaml"), "ctx")[0]
    two = make_cases(read_study(tmp_path / "two.yaml"), "ctx")[0]
    assert one.values == two.values and one.key != two.key


def test_final_is_each_columns_last_defined_value() -> None:
    """A NaN last row (an indeterminate force where the run ended) is not the final value."""
    import math

    import numpy as np

    from soagen.sweep.case_run import metric_value
    from soagen.sweep.study import Metric

    header = ["t", "a", "b"]
    table = np.array([[0.0, 1.0, 5.0], [1.0, 2.0, math.nan], [2.0, math.nan, math.nan]])
    assert metric_value(Metric("m", "final", ("a",)), header, table) == 2.0
    assert metric_value(Metric("m", "final", ("a", "b")), header, table) == 5.0
    nothing = np.array([[0.0, math.nan, math.nan]])
    assert math.isnan(metric_value(Metric("m", "final", ("a", "b")), header, nothing))
