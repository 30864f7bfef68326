"""Scenarios for ``soagen simulate``: initial state in physical terms and input histories.

A scenario file (YAML)::

    duration: 1.5            # s
    output_step: 0.01        # s between CSV rows (default 0.01)
    rtol: 1e-9               # integrator tolerances (defaults 1e-9)
    atol: 1e-9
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

An input expression may use t and the state: the coordinates by their names in
``model.json`` (names.q) and the joint rates as ``<joint>_d`` (names.qd).

Closed chains start from the nearest consistent state (Gauss-Newton on the closure, qd
projected onto G qd = 0); the report says how far the state had to move.
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from soagen.expressions import MATH_FUNCTIONS, ExpressionError, parse_expression
from soagen.runtime import GeneratedModel, Trajectory, simulate


class ScenarioError(ValueError):
    """A scenario that cannot be run; ``str()`` is the one-line report with its fix."""


InputFunction = Callable[[float, Mapping[str, float]], float]
"""An input's value at time t (s) and state (coordinate and rate names -> values)."""


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario: times (s), tolerances, parameters, initial state, inputs u(t)."""

    duration: float
    output_step: float
    rtol: float
    atol: float
    parameters: dict[str, float]
    q0: dict[str, float]
    qd0: dict[str, float]
    inputs: dict[str, InputFunction]
    outputs: dict[str, Any] = field(default_factory=dict)
    """Derived columns: name -> parsed expression over t and the other columns."""
    plots: list[dict[str, Any]] = field(default_factory=list)
    """PNG panels: {"x": column or "t", "y": [columns]}; empty: the default four."""
    stop: tuple[str, InputFunction] | None = None
    """(text, condition of t and the state): the run ends where it is first positive."""


def _input_function(label: str, spec: Any, file: str, state: frozenset[str]) -> InputFunction:
    """A function of (t, x) from a scenario value; ``label`` names it in errors."""
    if isinstance(spec, bool):
        raise ScenarioError(f"{file}: {label} is a boolean (give a number or expression)")
    if isinstance(spec, int | float):
        return lambda _t, _x, v=float(spec): v
    if isinstance(spec, str):
        try:
            expr = parse_expression(spec)
        except ExpressionError as exc:
            raise ScenarioError(f"{file}: {label}: {exc} (write an expression of t)") from exc
        unknown = sorted(expr.names - {"t"} - state)
        if unknown:
            raise ScenarioError(
                f"{file}: {label} uses unknown names {unknown} "
                "(scenario expressions know t, the coordinates names.q and rates names.qd)"
            )
        return lambda t, x: float(expr.evaluate({**x, "t": t}, MATH_FUNCTIONS))
    if isinstance(spec, dict) and set(spec) == {"table"}:
        table = np.asarray(spec["table"], dtype=float)
        if table.ndim != 2 or table.shape[1] != 2 or np.any(np.diff(table[:, 0]) <= 0):
            raise ScenarioError(f"{file}: {label}: table must be rows [t, value] with increasing t")
        return lambda t, _x: float(np.interp(t, table[:, 0], table[:, 1]))
    raise ScenarioError(
        f"{file}: {label} must be a number, an expression of t, or {{table: [[t, value], ...]}}"
    )


def joint_names(model: GeneratedModel) -> list[str]:
    """The joints' coordinate names (those of qd): q without the rolling contacts."""
    return [n.removesuffix("_d") for n in model.info["names"]["qd"]]


def load_scenario(path: str | Path, model: GeneratedModel) -> Scenario:
    """Read and check a scenario file against the model's names."""
    file = str(path)
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ScenarioError(f"{file}: cannot read the scenario: {exc}".splitlines()[0]) from exc
    allowed = {
        "duration",
        "output_step",
        "rtol",
        "atol",
        "parameters",
        "initial",
        "inputs",
        "outputs",
        "plots",
        "stop",
        "description",
    }
    if not isinstance(data, dict) or set(data) - allowed:
        extra = sorted(set(data) - allowed) if isinstance(data, dict) else []
        raise ScenarioError(
            f"{file}: unknown scenario keys {extra} (allowed: {', '.join(sorted(allowed))})"
        )
    names = model.info["names"]
    initial = data.get("initial") or {}
    for key, known in (("q", names["q"]), ("qd", joint_names(model))):
        for name in initial.get(key) or {}:
            if name not in known:
                raise ScenarioError(
                    f"{file}: initial {key} names unknown coordinate {name!r} "
                    f"(known: {', '.join(known)})"
                )
    inputs = data.get("inputs") or {}
    for name in inputs:
        if name not in names["tau"]:
            raise ScenarioError(
                f"{file}: unknown input {name!r} (inputs: {', '.join(names['tau']) or 'none'})"
            )
    for name in data.get("parameters") or {}:
        if name not in names["p"]:
            raise ScenarioError(
                f"{file}: unknown parameter {name!r} (parameters: "
                f"{', '.join(names['p']) or 'none'})"
            )
    state = frozenset(names["q"]) | frozenset(names["qd"])
    outputs = _derived_outputs(data.get("outputs") or {}, output_columns(model), file)
    plots = _plots(data.get("plots") or [], [*output_columns(model), *outputs], file)
    duration = float(data.get("duration", 1.0))
    if not duration > 0:
        raise ScenarioError(f"{file}: duration must be > 0 s")
    return Scenario(
        duration=duration,
        output_step=float(data.get("output_step", 0.01)),
        rtol=float(data.get("rtol", 1e-9)),
        atol=float(data.get("atol", 1e-9)),
        parameters={k: float(v) for k, v in (data.get("parameters") or {}).items()},
        q0={k: float(v) for k, v in (initial.get("q") or {}).items()},
        qd0={k: float(v) for k, v in (initial.get("qd") or {}).items()},
        inputs={k: _input_function(f"input {k!r}", v, file, state) for k, v in inputs.items()},
        outputs=outputs,
        plots=plots,
        stop=None
        if data.get("stop") is None
        else (
            str(data["stop"]),
            _input_function("the stop condition", data["stop"], file, state),
        ),
    )


def _derived_outputs(spec: Any, columns: list[str], file: str) -> dict[str, Any]:
    """Parse the ``outputs`` mapping: each an expression of t and earlier columns."""
    if not isinstance(spec, dict):
        raise ScenarioError(f"{file}: outputs must map names to expressions of the columns")
    known, out = {"t", *columns}, {}
    for name, text in spec.items():
        if name in known:
            raise ScenarioError(f"{file}: output {name!r} is already a column (rename it)")
        try:
            expr = parse_expression(str(text))
        except ExpressionError as exc:
            raise ScenarioError(f"{file}: output {name!r}: {exc}") from exc
        unknown = sorted(expr.names - known)
        if unknown:
            raise ScenarioError(
                f"{file}: output {name!r} uses unknown columns {unknown} "
                "(use t, the CSV's columns and outputs defined above it)"
            )
        out[str(name)] = expr
        known.add(str(name))
    return out


def _plots(spec: Any, columns: list[str], file: str) -> list[dict[str, Any]]:
    """Parse ``plots``: a list of panels, each [columns] or {x: column, y: [columns]}."""
    panels = []
    for k, panel in enumerate(spec if isinstance(spec, list) else [None]):
        if isinstance(panel, list):
            panel = {"x": "t", "y": panel}
        if not isinstance(panel, dict) or set(panel) - {"x", "y"} or "y" not in panel:
            raise ScenarioError(f"{file}: plots[{k}] must be [columns] or {{x: column, y: [...]}}")
        ys = panel["y"] if isinstance(panel["y"], list) else [panel["y"]]
        for name in [panel.get("x", "t"), *ys]:
            if name != "t" and name not in columns:
                raise ScenarioError(f"{file}: plots[{k}] names unknown column {name!r}")
        panels.append({"x": panel.get("x", "t"), "y": [str(y) for y in ys]})
    return panels


@dataclass
class Run:
    """A finished simulation: the trajectory, its inputs and parameters, the start shift."""

    model: GeneratedModel
    scenario: Scenario
    trajectory: Trajectory
    p: list[float]
    moved_by: float


def state_values(model: GeneratedModel, x: np.ndarray) -> dict[str, float]:
    """The state x = [q; qd] by name: coordinates (names.q) and rates (names.qd)."""
    names = model.info["names"]
    return dict(zip([*names["q"], *names["qd"]], np.asarray(x).tolist(), strict=True))


def input_values(model: GeneratedModel, scenario: Scenario, t: float, x: np.ndarray) -> np.ndarray:
    """The inputs tau at time t (s) and state x = [q; qd] (0 for inputs not given)."""
    at = state_values(model, x)
    return np.array([scenario.inputs[n](t, at) if n in scenario.inputs else 0.0
                     for n in model.info["names"]["tau"]])  # fmt: skip


def run(model: GeneratedModel, scenario: Scenario) -> Run:
    """Make the initial state consistent, then integrate (soagen.runtime.simulate)."""
    names = model.info["names"]
    p = [scenario.parameters.get(n, d) for n, d in zip(names["p"], model.parameter_defaults,
                                                       strict=True)]  # fmt: skip
    x0 = np.array([scenario.q0.get(n, 0.0) for n in names["q"]]
                  + [scenario.qd0.get(n, 0.0) for n in joint_names(model)])  # fmt: skip

    def u(t: float, x: np.ndarray) -> np.ndarray:
        return input_values(model, scenario, t, x)

    stop = None
    if scenario.stop is not None:
        condition = scenario.stop[1]

        def stop(t: float, x: np.ndarray) -> bool:
            return condition(t, state_values(model, x)) > 0

    traj = simulate(model, x0, scenario.duration, u, p, rtol=scenario.rtol, atol=scenario.atol,
                    h_max=scenario.output_step, stop=stop)  # fmt: skip
    return Run(model, scenario, traj, p, float(np.abs(traj.x[0] - x0).max()))


def _resample(run_: Run) -> tuple[np.ndarray, np.ndarray]:
    """States at the output times (linear interpolation of accepted steps, h <= output)."""
    t_out = np.arange(0.0, run_.trajectory.t[-1] + 1e-12, run_.scenario.output_step)
    traj = run_.trajectory
    x = np.column_stack([np.interp(t_out, traj.t, traj.x[:, k]) for k in range(traj.x.shape[1])])
    return t_out, x


def euler_zyx(R: np.ndarray) -> tuple[float, float, float]:
    """(yaw, pitch, roll) of R = Rz(yaw) Ry(pitch) Rx(roll) (rad; pitch in [-pi/2, pi/2])."""
    pitch = float(np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)))
    return float(np.arctan2(R[1, 0], R[0, 0])), pitch, float(np.arctan2(R[2, 1], R[2, 2]))


def bodies(model: GeneratedModel) -> list[str]:
    """Every link (arm by arm, base to tip), then load0, load1, ...: the posed bodies."""
    links = [link for arm in model.info["arms"] for link in arm["links"]]
    n_loads = model.functions["kinematics"].size2_out("p_loads")
    return [*links, *(f"load{k}" for k in range(n_loads))]


def output_columns(model: GeneratedModel) -> list[str]:
    """Names of the CSV columns after t, in the order :func:`output_row` fills them."""
    F, names = model.functions, model.info["names"]
    cols = [
        *names["q"],
        *names["qd"],
        *(f"{n}_dd" for n in joint_names(model)),
        *names["tau"],
    ]
    for body in bodies(model):
        cols += [f"{body}_{c}" for c in ("x", "y", "z", "yaw", "pitch", "roll")]
    cols += ["E_kin", "E_pot", "E_total"]
    if "grasp_wrenches" in F:
        cols += [f"grasp{g}_{c}" for g in range(F["grasp_wrenches"].size2_out(0))
                 for c in ("tx", "ty", "tz", "fx", "fy", "fz")]  # fmt: skip
    if "pseudo_torques" in F:
        cols += [f"T_{n}" for n in names["pseudo"]]
    if "contact_forces" in F:
        wheels = [c.removesuffix("_contact_x") for c in names["contacts"][::2]]
        cols += [f"{w}_{c}" for w in wheels for c in ("longitudinal", "lateral", "normal")]
        cols += [f"contact_total_{c}" for c in ("x", "y", "z")]
    if "outputs" in F:
        cols += list(names["outputs"])
    return cols


def output_row(model: GeneratedModel, x: np.ndarray, u: list[float], p: list[float]) -> list[float]:
    """Every output at state x and input u: the values of :func:`output_columns`."""
    F = model.functions
    n = len(model.info["names"]["q"])
    q, qd = x[:n], x[n:]
    row = [*x, *F["fd"](q, qd, u, p).full().ravel(), *u]
    kin = F["kinematics"](q=q, qd=qd, p=p)
    for frames in ("links", "loads"):  # world pose of every body: origin, ZYX angles
        positions, rotations = kin[f"p_{frames}"].full(), kin[f"R_{frames}"].full()
        for k in range(positions.shape[1]):
            row += [*positions[:, k], *euler_zyx(rotations[:, 3 * k : 3 * k + 3])]
    e_kin, e_pot = (float(v) for v in F["energy"](q, qd, p))
    row += [e_kin, e_pot, e_kin + e_pot]
    if "grasp_wrenches" in F:
        row += list(F["grasp_wrenches"](q, qd, u, p).full().T.ravel())
    if "pseudo_torques" in F:
        row += list(F["pseudo_torques"](q, qd, u, p).full().ravel())
    if "contact_forces" in F:
        per_wheel, total = F["contact_forces"](q, qd, u, p)
        row += [*per_wheel.full().T.ravel(), *total.full().ravel()]
    if "outputs" in F:
        row += list(F["outputs"](q, qd, u, p).full().ravel())
    return row


def write_outputs(run_: Run, out_dir: Path) -> tuple[Path, Path | None]:
    """``trajectory.csv`` with named columns (and ``trajectory.png`` when matplotlib is there).

    Columns: t, q, qd, qdd, inputs, the world pose of every link and load (origin, ZYX
    angles), energies, grasp wrenches, pseudo-joint torques, contact forces, the model's
    derived outputs, then the scenario's; NaN marks an indeterminate force.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    t_out, xs = _resample(run_)
    header = ["t", *output_columns(run_.model)]
    rows = []
    for t, x in zip(t_out, xs, strict=True):
        u = input_values(run_.model, run_.scenario, t, x).tolist()
        rows.append([t, *output_row(run_.model, x, u, run_.p)])
    table = np.array(rows)
    angles = {f"{b}_{a}" for b in bodies(run_.model) for a in ("yaw", "roll")}
    for k, name in enumerate(header):  # continuous Euler angles
        if name in angles:
            table[:, k] = np.unwrap(table[:, k])
    derived = []
    for row in table:  # the scenario's columns, from the unwrapped ones
        values = dict(zip(header, row.tolist(), strict=True))
        for name, expr in run_.scenario.outputs.items():
            values[name] = float(expr.evaluate(values, MATH_FUNCTIONS))
        derived.append([values[name] for name in run_.scenario.outputs])
    header += list(run_.scenario.outputs)
    table = np.column_stack([table, np.array(derived).reshape(len(table), -1)])
    csv_path = out_dir / "trajectory.csv"
    with open(csv_path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows([[f"{v:.12g}" for v in row] for row in table])
    panels = run_.scenario.plots
    return csv_path, _plot(table, header, run_.model.info, out_dir / "trajectory.png", panels)


def _plot(
    rows: np.ndarray,
    header: list[str],
    info: Mapping[str, Any],
    path: Path,
    chosen: list[dict[str, Any]] | None = None,
) -> Path | None:
    """The ``chosen`` panels, or pose (loads, or q), speeds, forces and energy against t."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    names = info["names"]

    def cols(pred: Callable[[str], bool]) -> list[str]:
        return [h for h in header[1:] if pred(h)]

    pose = cols(lambda h: h.startswith("load") and h[-2:] in ("_x", "_y", "_z", "aw", "ch"))
    forces = cols(lambda h: h.endswith(("_normal", "_longitudinal", "_lateral")))
    forces = forces or cols(lambda h: h.startswith("grasp") and h[-2:] in ("fx", "fy", "fz"))
    panels = [
        (pose or list(names["q"]), "pose (m, rad)"),
        (list(names["qd"]), "speeds qd (rad/s, m/s)"),
        (
            forces,
            "contact force (N)" if "contact_forces" in info["functions"] else "grasp force (N)",
        ),
        (["E_kin", "E_pot", "E_total"], "energy (J)"),
    ]
    layout = [{"x": "t", "y": c, "label": label} for c, label in panels if c]
    if chosen:
        layout = [{**panel, "label": ", ".join(panel["y"])} for panel in chosen]
    against_t = all(panel["x"] == "t" for panel in layout)
    fig, axes = plt.subplots(
        len(layout), 1, figsize=(8, 2.6 * len(layout)), sharex=against_t, squeeze=False
    )
    for ax, panel in zip(axes[:, 0], layout, strict=True):
        x = rows[:, header.index(panel["x"])]
        for name in panel["y"]:
            ax.plot(x, rows[:, header.index(name)], label=name)
        ax.set_ylabel(panel["label"])
        if panel["x"] != "t":
            ax.set_xlabel(panel["x"])
            ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6, ncol=4, loc="upper right")
    if against_t or layout[-1]["x"] == "t":
        axes[-1, 0].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def describe(run_: Run, paths: Mapping[str, Path | None]) -> str:
    """One-paragraph summary of a run for the terminal."""
    traj = run_.trajectory
    n = len(run_.model.info["names"]["q"])
    kin, pot = (float(v) for v in run_.model.functions["energy"](traj.x[0, :n], traj.x[0, n:],
                                                                  run_.p))  # fmt: skip
    lines = [
        f"{run_.model.info['name']}: {run_.scenario.duration} s in {len(traj.t) - 1} steps "
        f"(rtol {run_.scenario.rtol:g}); initial energy {kin + pot:.6g} J",
        f"initial state moved by {run_.moved_by:.2e} to satisfy the closure"
        if "closure" in run_.model.functions
        else "tree: no closure to satisfy",
    ]
    if run_.scenario.stop is not None and traj.t[-1] < run_.scenario.duration - 1e-12:
        lines.append(f"stopped at t = {traj.t[-1]:.4f} s: {run_.scenario.stop[0]} > 0")
    if paths.get("csv") is not None:
        derived = [*run_.model.info["names"].get("outputs", []), *run_.scenario.outputs]
        lines += events(Path(paths["csv"]), derived)
    lines += [f"wrote {p}" for p in paths.values() if p is not None]
    return "\n".join(lines)


AIRBORNE = 1e-6
"""A normal force below this (N) is zero: off the ground (the solve leaves ~1e-11 N)."""


def airborne_intervals(t: np.ndarray, normal: np.ndarray) -> list[tuple[float, float]]:
    """The time intervals (s) in which a wheel's normal force is zero (off the ground)."""
    off = np.asarray(normal) <= AIRBORNE
    out, k = [], 0
    while k < len(t):
        if not off[k]:
            k += 1
            continue
        j = k
        while j + 1 < len(t) and off[j + 1]:
            j += 1
        out.append((float(t[k]), float(t[min(j + 1, len(t) - 1)])))  # back on at j + 1
        k = j + 1
    return out


def events(csv_path: Path, derived: list[str]) -> list[str]:
    """Summary lines from a run's CSV: wheel lift-offs and the range of derived outputs."""
    with open(csv_path, encoding="utf-8") as fh:
        header = fh.readline().strip().split(",")
    table = np.loadtxt(csv_path, delimiter=",", skiprows=1, ndmin=2)
    t, lines = table[:, 0], []
    for k, name in enumerate(header):
        if name.endswith("_normal"):
            spans = airborne_intervals(t, table[:, k])
            if spans:
                listed = ", ".join(f"{a:.3f}-{b:.3f} s" for a, b in spans)
                lines.append(f"wheel {name.removesuffix('_normal')} off the ground: {listed}")
    for name in derived:
        col = table[:, header.index(name)]
        if np.all(np.isnan(col)):
            lines.append(f"{name}: undefined (NaN) throughout")
            continue
        k_max, k_min = int(np.nanargmax(col)), int(np.nanargmin(col))
        lines.append(
            f"{name}: min {col[k_min]:.4g} at {t[k_min]:.3f} s, max {col[k_max]:.4g} at "
            f"{t[k_max]:.3f} s"
        )
    return lines
