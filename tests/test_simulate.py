"""soagen simulate: scenarios, consistent start, CSV columns, energy bookkeeping, errors."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from soagen.cli import main
from tests.conftest import EXAMPLES

SCENARIOS = EXAMPLES / "scenarios"


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


def test_tree_scenario_writes_named_columns_and_plot(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    scenario = SCENARIOS / "seven_link_arm_swing.yaml"
    args = ["simulate", str(EXAMPLES / "seven_link_arm.yaml"), "--scenario", str(scenario)]
    assert main([*args, "--out", str(tmp_path)]) == 0
    header, data = read_csv(tmp_path / "trajectory.csv")
    assert header[:3] == ["t", "link1", "link2"] and "tau_link2" in header
    assert data[0, header.index("link2")] == 0.8
    assert np.allclose(data[:, header.index("tau_link2")], 5.0)
    assert data[-1, 0] == 1.0
    assert (tmp_path / "trajectory.png").stat().st_size > 10_000
    assert "tree: no closure" in capsys.readouterr().out


def test_closed_chain_scenario_starts_consistent(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["simulate", str(EXAMPLES / "five_bar.yaml"), "--scenario",
                 str(SCENARIOS / "five_bar_drop.yaml"), "--out", str(tmp_path)]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "initial state moved by" in out
    header, data = read_csv(tmp_path / "trajectory.csv")
    assert "grasp1_fx" in header
    t = data[:, 0]
    tau = data[:, header.index("tau_left_upper")]
    assert abs(np.interp(0.5, t, tau) - 0.3) < 1e-9  # the table input


def test_bad_scenarios_are_one_line_errors(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """Through the CLI: exit 2 and one line ``file:line: key: problem (fix)``."""
    bad = tmp_path / "bad.yaml"
    for text, message in [
        ("inputs: {tau_nope: 1}", "bad.yaml:1: inputs.tau_nope: unknown input 'tau_nope'"),
        ("speed: 3", "bad.yaml:1: speed: unknown scenario keys ['speed']"),
        ("duration: 1\nrtol: 0\natol: 0", "bad.yaml:2: rtol: 0 is outside [1e-13, 0.01]"),
        ("inputs: {tau_link1: '1/(t-t)'}", "'1/(t-t)' cannot be computed at t = 0 s"),
    ]:
        bad.write_text(text)
        code = main(["simulate", str(EXAMPLES / "seven_link_arm.yaml"), "--scenario", str(bad),
                     "--out", str(tmp_path / "o")])  # fmt: skip
        err = capsys.readouterr().err
        assert code == 2 and message in err and err.count("\n") == 1, err
    assert not (tmp_path / "o").exists()
