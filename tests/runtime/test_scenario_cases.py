"""Scenario failure paths, one table row per case (issue 14): located errors or clean stops.

``LOAD`` rows must be refused by :func:`soagen.runtime.scenario_file.load_scenario` with one line
``file:line: key: problem (fix)``; ``STOPS`` rows load, run and end early with what was
computed written (CSV first line ``# incomplete: <reason>``, the last row where the run
ended). Each run is bounded (small durations or limits), so none can hang. Before this
table (issue 14), the stopping cases hung (rtol 0, output_step 0, a NaN parameter,
l1 = 0, a 1e6 feedback gain, 10**(50*t), qd0 = 1e8) or printed a traceback (wrong types,
1/(t-t), sqrt(-1-t)).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from soagen.model.parse import load_topology
from soagen.pipeline import generate
from soagen.runtime.integrate import Limits, OutputGrid, simulate
from soagen.runtime.model import GeneratedModel, load_model
from soagen.runtime.outputs import read_trajectory, write_outputs
from soagen.runtime.scenario import Run, run
from soagen.runtime.scenario_file import ScenarioError, load_scenario
from tests.conftest import EXAMPLES, GENERATED

SPRING_ENDS_MEET = """\
name: spring_ends_meet
arms:
  - name: arm
    links:
      - {name: rod, joint: {type: revolute, axis: [0, 1, 0]}, mass: 1.0, com: [0, 0, -0.5],
         inertia: {ixx: 0.08, iyy: 0.08, izz: 0.001}}
forces:
  - {name: tether, type: spring, from: {point: [0, 0, -1]},
     to: {body: rod, point: [0, 0, -1]}, stiffness: 50, free_length: 0.8}
"""
"""A spring whose two ends coincide at q = 0: fd(q = 0) is NaN (no direction)."""


@cache
def model(name: str) -> GeneratedModel:
    if name == "spring_ends_meet":
        import tempfile

        folder = Path(tempfile.mkdtemp(prefix="soagen-test-")) / "m"
        source = folder.parent / "spring_ends_meet.yaml"
        source.write_text(SPRING_ENDS_MEET)
        generate(source, folder)
        return load_model(folder)
    return load_model(GENERATED / name)


@dataclass(frozen=True)
class Load:
    model: str
    text: str
    line: int
    message: str


LOAD = [
    Load("double_pendulum", "initial: [1, 2]", 1, "initial: expected a mapping, got a list"),
    Load("double_pendulum", "initial: {q: {upper: abc}}", 1,
         "initial.q.upper: expected a number, got the string 'abc'"),
    Load("double_pendulum", "duration: 1\nrtol: 0\natol: 0", 2, "rtol: 0 is outside"),
    Load("double_pendulum", "atol: 0", 1, "atol: 0 is outside"),
    Load("double_pendulum", "rtol: -1", 1, "rtol: -1 is outside"),
    Load("double_pendulum", "rtol: 0.5", 1, "rtol: 0.5 is outside"),
    Load("double_pendulum", "output_step: 0", 1, "output_step: must be > 0 s"),
    Load("double_pendulum", "output_step: -0.01", 1, "output_step: must be > 0 s"),
    Load("double_pendulum", "duration: 0", 1, "duration: must be > 0 s"),
    Load("double_pendulum", "duration: .inf", 1, "duration: '.inf' is not a finite number"),
    Load("double_pendulum", "duration: abc", 1, "duration: expected a number"),
    Load("double_pendulum", "parameters: {l1: .nan}", 1,
         "parameters.l1: '.nan' is not a finite number"),
    Load("double_pendulum", "parameters: {l1: 0}", 1, "the mass matrix at the initial state is "
         "singular or not positive definite (eigenvalues 0 .. 0.0225) with l1 = 0"),
    Load("double_pendulum", "parameters: {m1: -1}", 1, "not positive definite"),
    Load("double_pendulum", "parameters: {nope: 1}", 1, "unknown parameter 'nope'"),
    Load("double_pendulum", "initial: {qd: {upper: 1.0e8}}", 1,
         "initial.qd.upper: 100000000.0 is not a finite number of magnitude <= 1e+06"),
    Load("double_pendulum", "inputs: {tau_upper: '1/(t-t)'}", 1,
         "inputs.tau_upper: '1/(t-t)' cannot be computed at t = 0 s: float division by zero"),
    Load("double_pendulum", "inputs: {tau_upper: 'sqrt(-1-t)'}", 1,
         "inputs.tau_upper: 'sqrt(-1-t)' cannot be computed at t = 0 s: math domain error"),
    Load("double_pendulum", "inputs: {tau_upper: '(-1)**0.5'}", 1, "not a real number"),
    Load("double_pendulum", "inputs:\n  tau_upper: {table: [[0, 1], [1, .nan]]}", 2,
         "'.nan' is not a finite number"),
    Load("double_pendulum", "inputs: {tau_upper: {table: [[0, 1], [0, 2]]}}", 1,
         "the times must increase"),
    Load("double_pendulum", "inputs: {tau_upper: {table: [[0, a]]}}", 1,
         "inputs.tau_upper.table.0.1: expected a number, got the string 'a'"),
    Load("double_pendulum", "inputs: {tau_upper: [1, 2]}", 1, "got a list"),
    Load("double_pendulum", "stop: 3", 1, "stop: got the number 3"),
    Load("double_pendulum", "stop: '1/(t-t)'", 1, "stop: '1/(t-t)' cannot be computed"),
    Load("double_pendulum", "max_steps: 1.5", 1, "max_steps: got the number 1.5"),
    Load("double_pendulum", "time_limit: -1", 1, "time_limit: must be > 0 s"),
    Load("double_pendulum", "outputs: {a: [1]}", 1, "outputs.a: got a list"),
    Load("double_pendulum", "plots: [{x: t}]", 1, "plots.0: must be [columns]"),
    Load("double_pendulum", "initial: {q: {upper: 1}, qdd: {}}", 1, "initial.qdd: unknown key"),
    Load("double_pendulum", "a: [", 1, "not valid YAML"),
    Load("double_pendulum", "- 1", 1, "the scenario is a list"),
    Load("double_pendulum", "duration: !!python/object:os.system 1", 1,
         "could not determine a constructor"),
    Load("double_pendulum", "\n\nrtol: 1e-9\ndurration: 1", 4, "did you mean 'duration'?"),
    # several problems: the first in line order, whatever the order of the checks
    Load("double_pendulum", "inputs: {tau_upper: zz}\nduration: abc", 1,
         "inputs.tau_upper: uses unknown names ['zz']"),
    Load("double_pendulum", "plots: [[nope]]\nrtol: 0\nspeed: 1", 1,
         "plots.0: names unknown column 'nope'"),
    Load("double_pendulum", "outputs: {a: nope}\ninitial: {q: {elbow: 1}}", 1,
         "outputs.a: uses unknown columns ['nope']"),
]  # fmt: skip


@pytest.mark.parametrize("case", LOAD, ids=lambda c: c.text[:40])
def test_bad_scenario_is_one_located_line(case: Load, tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(case.text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, model(case.model))
    text = str(info.value)
    assert text.startswith(f"{path}:{case.line}: "), text
    assert case.message in text and "\n" not in text and text.endswith(")"), text


def test_yaml_12_numbers_in_scenarios(tmp_path: Path) -> None:
    """``1e-3``, ``-.5`` and ``+.25`` are numbers (PyYAML's YAML 1.1 reads them as strings)."""
    path = tmp_path / "s.yaml"
    path.write_text("duration: 1e-2\noutput_step: 5e-3\nparameters: {k: +.25}\n"
                    "initial: {q: {upper: -.5}}\nrtol: 1e-10\n")  # fmt: skip
    scenario = load_scenario(path, model("double_pendulum"))
    assert (scenario.duration, scenario.output_step, scenario.rtol) == (1e-2, 5e-3, 1e-10)
    assert scenario.parameters == {"k": 0.25} and scenario.q0 == {"upper": -0.5}


def test_parameter_overrides_rechecked_by_the_topology_rules(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("parameters: {m2: -0.5}\n")
    topology = load_topology(EXAMPLES / "double_pendulum.yaml")
    with pytest.raises(ScenarioError, match=r"s\.yaml:1: parameters\.m2: with these values "
                       r"negative mass -0\.5 kg in .*double_pendulum\.yaml"):  # fmt: skip
        load_scenario(path, model("double_pendulum"), topology)
    path.write_text("parameters: {m2: 0.7, l1: 0.5}\n")
    assert load_scenario(path, model("double_pendulum"), topology).parameters["m2"] == 0.7


@dataclass(frozen=True)
class Stop:
    model: str
    text: str
    reason: str
    """Expected in the one-line reason (``Run.incomplete``)."""


STOPS = [
    Stop("spring_ends_meet", "duration: 1", "t = 0 s: the derivative is not finite in rod_d: "
         "the forces are undefined here: most likely a spring or damper whose two ends "
         "coincide"),
    Stop("double_pendulum", "duration: 1\nmax_steps: 20000\ninitial: {q: {upper: 0.1}}\n"
         "inputs: {tau_upper: '1.0e6*upper'}", "the run would need"),
    Stop("double_pendulum", "duration: 8\nmax_steps: 20000\ninputs: {tau_upper: '10**(50*t)'}",
         "the run would need"),
    Stop("double_pendulum", "duration: 8\ninputs: {tau_upper: '10**(50*t)'}\n"
         "initial: {qd: {upper: 1.0e5}}\nmax_steps: 3000", "the largest state entry is upper_d"),
    Stop("double_pendulum", "duration: 8\ninputs: {tau_upper: 'sqrt(0.5 - t)'}",
         "s.yaml:2: inputs.tau_upper = 'sqrt(0.5 - t)' cannot be computed at t = 0.5"),
    Stop("double_pendulum", "duration: 1e6\ntime_limit: 0.5", "the wall-clock limit of 0.5 s"),
    Stop("double_pendulum", "duration: 1e6\nmax_steps: 300", "the step limit of 300 steps"),
    Stop("double_pendulum", "duration: 2\nstop: 'sqrt(0.2 - t) - 1'",
         "s.yaml:2: stop = 'sqrt(0.2 - t) - 1' cannot be computed at t = 0.2"),
]  # fmt: skip


@pytest.mark.parametrize("case", STOPS, ids=lambda c: c.text[:40])
def test_run_stops_cleanly_with_what_was_computed(case: Stop, tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(case.text)
    m = model(case.model)
    scenario = load_scenario(path, m)
    start = time.perf_counter()
    result = run(m, scenario, progress=False)
    assert time.perf_counter() - start < 30
    reason = result.incomplete
    assert reason is not None and case.reason in reason and "\n" not in reason, reason
    traj = result.trajectory
    assert traj.t_out[-1] == traj.t[-1] < scenario.duration  # the end of the run is a row
    csv_path, _ = write_outputs(result, tmp_path / "out")
    assert csv_path.read_text().startswith(f"# incomplete: {reason}\n")
    header, rows, noted = read_trajectory(csv_path)
    assert noted == reason and rows.shape == (len(traj.t_out), len(header))
    assert np.array_equal(rows[:, 0], traj.t_out)


def test_ctrl_c_ends_the_run_with_what_was_computed(tmp_path: Path) -> None:
    """KeyboardInterrupt in the loop: a marked-incomplete run, written up to there."""
    m = model("double_pendulum")
    path = tmp_path / "s.yaml"
    path.write_text("duration: 1e6\n")
    scenario = load_scenario(path, m)
    calls = [0]

    def inputs(t: float, x: np.ndarray) -> np.ndarray:
        calls[0] += 1
        if t > 0.25:
            raise KeyboardInterrupt
        return np.zeros(1)

    traj = simulate(m, np.zeros(4), 1e6, inputs, t_out=scenario.output_times()[:100])
    assert traj.interrupted and traj.incomplete is not None
    assert traj.incomplete.endswith("interrupted (Ctrl-C)")
    assert 0.2 < traj.t[-1] <= 0.26 and traj.t_out[-1] == traj.t[-1]
    assert np.allclose(np.diff(traj.t_out[:-1]), 0.01)
    result = Run(m, scenario, traj, m.parameter_defaults, 0.0)
    with pytest.raises(KeyboardInterrupt):  # written first, then the interrupt goes on
        write_outputs(result, tmp_path / "out")
    _, rows, reason = read_trajectory(tmp_path / "out" / "trajectory.csv")
    assert reason == traj.incomplete and rows[-1, 0] == traj.t[-1]


def test_a_real_sigint_ends_the_run(tmp_path: Path) -> None:
    """SIGINT to the process during a long run: ended within a second, marked interrupted."""
    import os
    import signal
    import threading

    m = model("double_pendulum")
    timer = threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    start = time.perf_counter()
    traj = simulate(m, np.array([0.5, 0, 0, 0]), 1e6, t_out=OutputGrid(0.01, 1e6))
    timer.join()
    assert traj.interrupted and time.perf_counter() - start < 2.5
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_nan_never_passes(tmp_path: Path) -> None:
    """A state that turns NaN through a projection or an input is a stop, not a row."""
    m = model("double_pendulum")
    traj = simulate(m, np.array([0.1, 0, 0, 0]), 1.0, lambda t, _x: [math.nan if t > 0.1 else 0])
    assert traj.incomplete is not None and "tau_upper" in traj.incomplete
    assert np.all(np.isfinite(traj.x_out)) and np.all(np.isfinite(traj.x))
    traj = simulate(m, np.array([math.nan, 0, 0, 0]), 1.0)
    assert traj.incomplete is not None and "initial state is not finite in upper" in (
        traj.incomplete
    )
    with pytest.raises(ValueError, match="rtol must be a finite number > 0"):
        simulate(m, np.zeros(4), 1.0, rtol=0.0)
    with pytest.raises(ValueError, match="t_end must be a finite number > 0"):
        simulate(m, np.zeros(4), math.inf)
    floor = simulate(m, np.array([3.0, 0, 0, 0]), 1.0, limits=Limits(min_step_factor=1e-2))
    assert floor.incomplete is not None and "the step size fell to" in floor.incomplete
