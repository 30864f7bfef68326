"""Scenarios for ``soagen simulate``: initial state in physical terms and input histories.

docs/scenarios.md describes every key with an example. In short::

    duration: 1.5            # s
    output_step: 0.01        # s between CSV rows (default 0.01); the end is always a row
    rtol: 1e-9               # integrator tolerances (defaults 1e-9)
    atol: 1e-9
    max_steps: 1000000       # limits of the run (defaults: see docs/scenarios.md)
    time_limit: 600          # wall-clock s
    parameters: {h: 0.2}     # overrides of the model's parameter defaults
    initial:
      q: {link1: 0.1}        # positions by name (rad, m; model.json names.q); others 0
      qd: {link1: 0.0}       # joint velocities by joint name; others 0
    inputs:                  # by input name (model.json names.tau); others 0
      tau_link1: 0.5                       # a constant
      tau_link2: "1.0*sin(2*t)"            # an expression of t
      tau_link3: {table: [[0, 0], [1, 2]]} # piecewise linear in t, held after the end
      tau_link4: "-5*(link4 - 0.2) - 0.5*link4_d"   # state feedback (names.q, names.qd)
    stop: "link1**2 - 1"     # end the run where positive (t, names.q, names.qd)
    outputs:                 # derived CSV columns: expressions of t and other columns
      LTR: "(fl_normal - fr_normal) / (fl_normal + fr_normal)"
    plots:                   # panels of the PNG (default: pose, speeds, forces, energy)
      - [fl_normal, fr_normal]         # columns against t
      - {x: load0_x, y: [load0_y]}     # or against another column (a path)

Every value is checked by :func:`load_scenario` (one line ``file:line: key: problem
(fix)``, :class:`ScenarioError`). :func:`run` never raises for what happens while
integrating: an early end is ``Run.incomplete`` (one line) with what was computed, and
:func:`write_outputs` marks the CSV (first line ``# incomplete: <reason>``) and the plot.
Closed chains start from the nearest consistent state (Gauss-Newton on the closure, qd
projected onto G qd = 0); the report says how far the state had to move.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from soagen.runtime.columns import state_values
from soagen.runtime.integrate import Limits, OutputGrid, Trajectory, simulate
from soagen.runtime.model import GeneratedModel
from soagen.runtime.scenario_file import Scenario, _start, input_values


@dataclass
class Run:
    """A simulation: the trajectory, its inputs and parameters, the start shift.

    ``incomplete`` is None for a run that reached its end (or its stop condition), else
    the one-line reason it ended early (the trajectory holds what was computed up to
    then); ``interrupted`` is true when that reason is Ctrl-C.
    """

    model: GeneratedModel
    scenario: Scenario
    trajectory: Trajectory
    p: list[float]
    moved_by: float

    @property
    def incomplete(self) -> str | None:
        return self.trajectory.incomplete

    @property
    def interrupted(self) -> bool:
        return self.trajectory.interrupted


PROGRESS_AFTER = 3.0
"""Runs longer than this (wall-clock s) report their progress on stderr."""


def progress_printer(duration: float, every: float = 5.0) -> Callable[[float, int, float], None]:
    """A ``progress(t, steps, wall)`` for :func:`simulate`: one stderr line every ``every`` s."""
    last = [-math.inf]

    def report(t: float, steps: int, wall: float) -> None:
        if wall < PROGRESS_AFTER or wall - last[0] < every:
            return
        last[0] = wall
        print(f"simulate: t = {t:.6g} / {duration:g} s ({100 * t / duration:.3g} %), "
              f"{t / wall:.3g} s of model time per s, {steps} steps (Ctrl-C stops and "
              "writes what was computed)", file=sys.stderr, flush=True)  # fmt: skip

    return report


def run(model: GeneratedModel, scenario: Scenario, progress: bool = True) -> Run:
    """Make the initial state consistent, then integrate (soagen.runtime.integrate.simulate).

    Never raises for what happens while integrating: an early end (a NaN, a limit, an
    input that cannot be computed, Ctrl-C) is ``Run.incomplete`` with what was computed.
    ``progress``: report on stderr for runs longer than :data:`PROGRESS_AFTER` s.
    """
    p, x0 = _start(model, scenario)

    def u(t: float, x: np.ndarray) -> np.ndarray:
        return input_values(model, scenario, t, x)

    stop = None
    if scenario.stop is not None:
        condition = scenario.stop[1]

        def stop(t: float, x: np.ndarray) -> bool:
            return condition(t, state_values(model, x)) > 0

    limits = Limits(max_steps=scenario.max_steps, wall_seconds=scenario.time_limit)
    traj = simulate(model, x0, scenario.duration, u, p, rtol=scenario.rtol, atol=scenario.atol,
                    h_max=scenario.output_step, stop=stop,
                    t_out=OutputGrid(scenario.output_step, scenario.duration),
                    limits=limits,
                    progress=progress_printer(scenario.duration) if progress else None)  # fmt: skip
    return Run(model, scenario, traj, p, float(np.abs(traj.x[0] - x0).max()))
