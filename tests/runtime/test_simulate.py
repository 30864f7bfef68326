"""soagen simulate: scenarios, consistent start, CSV columns, energy bookkeeping, errors."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from soagen.cli import main
from tests.checks import worst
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


def test_rows_between_steps_match_the_kane_cart(tmp_path: Path) -> None:
    """Cart scenario A: CSV rows (mostly between steps) against the Kane reference.

    The reference is tests/peers/kane_cart.py (DOP853, rtol 1e-12) at the row times.

    Measured here: 7.6e-10 (rad, m) worst over pose and spins at the scenario's rtol
    1e-10; with the former linear interpolation of accepted steps it was 2.3e-4.
    """
    from soagen.runtime.model import load_model
    from soagen.runtime.outputs import read_trajectory, write_outputs
    from soagen.runtime.scenario import run
    from soagen.runtime.scenario_file import load_scenario
    from tests.conftest import GENERATED
    from tests.peers import kane_cart

    model = load_model(GENERATED / "two_wheeled_cart")
    result = run(model, load_scenario(SCENARIOS / "two_wheeled_cart_A.yaml", model))
    header, rows, reason = read_trajectory(write_outputs(result, tmp_path)[0])
    assert reason is None and rows[-1, 0] == 1.5 and len(rows) == 151
    t = rows[:, 0]
    between = ~np.isin(t, result.trajectory.t)
    assert between.sum() > 100  # the rows are not the steps: the test sees the interpolant
    start = dict.fromkeys(kane_cart.STATE_NAMES, 0.0)
    start["theta"] = 0.1
    ref = kane_cart.simulate(0.2, start, lambda _t: (0.5, 0.2), 1.5, t)

    def col(name: str) -> np.ndarray:
        return rows[:, header.index(name)]

    ours = {
        "x": col("load0_x"),
        "y": col("load0_y"),
        "psi": col("wheel_left_heading"),
        "theta": col("wheel_left_spin") - col("hub_left"),
        "phi1": col("wheel_left_spin"),
        "phi2": col("wheel_right_spin"),
        "phi1_d": col("wheel_left_spin_d"),
        "phi2_d": col("wheel_right_spin_d"),
    }
    errors = {n: float(np.max(np.abs(v - ref[n]) / np.maximum(1.0, np.abs(ref[n]))))
              for n, v in ours.items()}  # fmt: skip
    assert worst(errors.values()) < 2e-8, (
        errors
    )  # NaN-safe; seen 7.6e-10 (pose), 7.3e-9 (spin rates)
    energy = float(np.max(np.abs(col("E_total") - ref["energy"])))
    assert energy < 1e-7, energy  # seen 2.6e-8 J (4e-3 J with linear interpolation)


def test_closed_chain_rows_match_a_tight_solution(tmp_path: Path) -> None:
    """Five-bar drop at rtol 1e-11 for 0.5 s: rows against scipy DOP853 at rtol 1e-13.

    The reference integrates the same generated ode (no projection, same start).

    Measured here: 5.1e-10 (the accepted steps 2.3e-10). Later the drop is sensitive to
    its start: the two solutions part at ~5e-7 by 1 s, both for rows and steps.
    """
    from scipy.integrate import solve_ivp

    from soagen.runtime.model import load_model
    from soagen.runtime.scenario import run
    from soagen.runtime.scenario_file import input_values, load_scenario
    from tests.conftest import GENERATED

    model = load_model(GENERATED / "five_bar")
    scenario_file = tmp_path / "s.yaml"
    scenario_file.write_text(
        (SCENARIOS / "five_bar_drop.yaml").read_text().replace("duration: 2.0", "duration: 0.5")
        + "rtol: 1e-11\natol: 1e-11\n"
    )
    scenario = load_scenario(scenario_file, model)
    result = run(model, scenario)
    traj = result.trajectory
    ode = model.functions["ode"]

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        return ode(x, input_values(model, scenario, t, x), []).full().ravel()

    ref = solve_ivp(rhs, (0.0, scenario.duration), traj.x_out[0], method="DOP853", rtol=1e-13,
                    atol=1e-13, t_eval=traj.t_out)  # fmt: skip
    between = ~np.isin(traj.t_out, traj.t)
    assert between.sum() > 40 and traj.t_out[-1] == 0.5 and len(traj.t_out) == 51
    worst = float(np.max(np.abs(traj.x_out - ref.y.T)))
    assert worst < 5e-9, worst  # seen 5.1e-10


def test_end_time_is_a_row_and_numbers_round_trip(tmp_path: Path) -> None:
    """0.007 into 0.03: rows 0, 0.007, ..., 0.028 and 0.03; CSV text parses back exactly."""
    from soagen.runtime.model import load_model
    from soagen.runtime.outputs import read_trajectory, write_outputs
    from soagen.runtime.scenario import run
    from soagen.runtime.scenario_file import load_scenario
    from tests.conftest import GENERATED

    model = load_model(GENERATED / "seven_link_arm")
    path = tmp_path / "s.yaml"
    path.write_text("duration: 0.03\noutput_step: 0.007\ninitial: {q: {link2: 0.8}}\n")
    result = run(model, load_scenario(path, model))
    _, rows, reason = read_trajectory(write_outputs(result, tmp_path)[0])
    assert reason is None
    assert rows[:, 0].tolist() == [0.0, 0.007, 0.014, 0.021, 0.028, 0.03]
    n = len(model.info["names"]["x"])
    assert np.array_equal(rows[:, 1 : 1 + n], result.trajectory.x_out)  # bit for bit
    assert np.array_equal(result.trajectory.x_out[-1], result.trajectory.x[-1])
