"""Compare a generated model with the independent numerical solution of the same system.

Trees: soagen.numeric (numpy Featherstone). Closed chains: soagen.numeric_closure (a KKT
least-squares solve over all joints with each load as a free body). Neither shares code
with the symbolic path beyond the parsed topology. Checked at random consistent states
and along a simulated trajectory of the generated ``ode``.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from soagen.build import BuiltModel
from soagen.expressions import evaluate_float
from soagen.numeric import NumericModel
from soagen.numeric_closure import ClosedChainNumeric
from soagen.runtime import ClosureProjection, rk4_step
from soagen.topology import (
    Attachment,
    ForceElement,
    Grasp,
    Inertia,
    Joint,
    Link,
    Placement,
    Topology,
)

State = tuple[np.ndarray, np.ndarray, np.ndarray]


@dataclass
class Comparison:
    """Largest differences per output: absolute, and relative to the reference's size."""

    rows: dict[str, tuple[float, float]] = field(default_factory=dict)

    def add(self, name: str, actual: np.ndarray, expected: np.ndarray) -> None:
        actual, expected = np.asarray(actual, float), np.asarray(expected, float)
        diff = float(np.abs(actual - expected).max()) if expected.size else 0.0
        rel = diff / max(1.0, float(np.abs(expected).max()) if expected.size else 1.0)
        old = self.rows.get(name, (0.0, 0.0))
        self.rows[name] = (max(old[0], diff), max(old[1], rel))

    def worst(self) -> float:
        return max((rel for _, rel in self.rows.values()), default=0.0)

    def table(self, tol: float) -> str:
        """Text table: output, max abs difference, max relative difference, verdict."""
        lines = [f"{'output':28s} {'max |diff|':>12s} {'max rel':>10s}  (tol {tol:.0e})"]
        for name, (diff, rel) in self.rows.items():
            verdict = "ok" if rel <= tol else "FAIL"
            lines.append(f"{name:28s} {diff:12.3e} {rel:10.2e}  {verdict}")
        return "\n".join(lines)


def loads_welded_to_carriers(topology: Topology) -> Topology:
    """The tree the generated M, C, J describe: each load's shares welded to their tips.

    A grasp with a share s of its load gets a fixed last link at its tip frame with s of
    the load's mass and inertia (centre of mass and inertia expressed in the tip frame);
    by default the first grasp's arm carries it all. Force elements on a load act on the
    first grasp's link. Numbers only (parameters at their defaults): this is
    reference-side code for comparisons.
    """
    from soagen.numeric import rpy_matrix

    env = topology.parameter_defaults
    arms = list(topology.arms)
    forces = list(topology.forces)

    def grasp_placement(grasp: Grasp) -> tuple[np.ndarray, np.ndarray]:
        """(R_LT, p_LT): the grasp frame in the load frame."""
        R_LT = rpy_matrix(*(evaluate_float(v, env) for v in grasp.rpy))
        return R_LT, np.array([evaluate_float(v, env) for v in grasp.position])

    for load in topology.loads:
        com_L = np.array([evaluate_float(v, env) for v in load.com])
        I_L = np.array([[evaluate_float(v, env) for v in row] for row in load.inertia.rows()])
        for j, grasp in enumerate(load.grasps):
            if grasp.share == 0 and j > 0:  # the carrier's link also takes the load's forces
                continue
            a = next(i for i, arm in enumerate(arms) if arm.name == grasp.arm)
            R_LT, p_LT = grasp_placement(grasp)
            com_T = R_LT.T @ (com_L - p_LT)
            I_T = grasp.share * (R_LT.T @ I_L @ R_LT)
            arm = arms[a]
            link = Link(
                name=f"{load.name}_carried" if j == 0 else f"{load.name}_share_{grasp.arm}",
                joint=Joint(
                    f"{load.name}_weld_{j}",
                    "fixed",
                    (0.0, 0.0, 1.0),
                    "zxy",
                    False,
                    (),
                    (),
                    (),
                    None,
                ),
                offset=arm.tip.position,
                rpy=arm.tip.rpy,
                mass=grasp.share * evaluate_float(load.mass, env),
                com=(float(com_T[0]), float(com_T[1]), float(com_T[2])),
                inertia=Inertia(I_T[0, 0], I_T[1, 1], I_T[2, 2], I_T[0, 1], I_T[0, 2], I_T[1, 2]),
                line=None,
            )
            arms[a] = replace(arm, links=(*arm.links, link), tip=Placement())
        R_LT, p_LT = grasp_placement(load.grasps[0])
        carried = f"{load.name}_carried"
        forces = [_moved_to_link(f, load.name, carried, R_LT, p_LT, env) for f in forces]
    return replace(topology, arms=tuple(arms), loads=(), forces=tuple(forces))


def _moved_to_link(
    element: ForceElement,
    load: str,
    link: str,
    R_LT: np.ndarray,
    p_LT: np.ndarray,
    env: dict[str, float],
) -> ForceElement:
    """A force element on ``load`` re-expressed on the carried link (the tip frame T)."""

    def move(end: Attachment) -> Attachment:
        if end.body != load:
            return end
        r = R_LT.T @ (np.array([evaluate_float(v, env) for v in end.point]) - p_LT)
        return Attachment(link, (float(r[0]), float(r[1]), float(r[2])))

    direction = element.direction
    if element.kind == "force" and element.frame == "body" and element.ends[0].body == load:
        d = R_LT.T @ np.array([evaluate_float(v, env) for v in direction])
        direction = (float(d[0]), float(d[1]), float(d[2]))
    return replace(element, ends=tuple(move(e) for e in element.ends), direction=direction)


def _random_states(
    topology: Topology, ref: ClosedChainNumeric | None, n: int, seed: int
) -> Iterator[State]:
    rng = np.random.default_rng(seed)
    n_q, n_v = len(topology.position_names), len(topology.state_dofs)
    for _ in range(n):
        q, qd = rng.uniform(-0.3, 0.3, n_q), rng.normal(size=n_v)
        if ref is not None:
            q, qd = ref.project_consistent(q, qd)
        yield q, qd, rng.normal(size=len(topology.input_names))


def _rk4_trajectory(
    ode: ca.Function,
    x0: np.ndarray,
    u: np.ndarray,
    p: list[float],
    duration: float,
    steps: int,
    project: ClosureProjection | None = None,
) -> list[np.ndarray]:
    """States of the generated ode under constant input u, fixed-step RK4.

    Closed chains are moved back onto the closure after every step (``project``): off it
    the six-step and KKT solutions differ by the drift, which is not what is compared.
    """
    out = [x0.copy()]
    for _ in range(steps):
        x = rk4_step(ode, out[-1], u, p, duration / steps)
        out.append(x if project is None else project(x)[0])
    return out


def _grasp_joint_forces(topology: Topology, J: np.ndarray, wrenches: np.ndarray) -> np.ndarray:
    """Sum over grasps of J_arm^T F_grasp: what the grasp wrenches do to the joints."""
    arm = {a.name: i for i, a in enumerate(topology.arms)}
    grasp_arm = [arm[g.arm] for load in topology.loads for g in load.grasps]
    return sum(J[6 * a : 6 * a + 6].T @ wrenches[i] for i, a in enumerate(grasp_arm))


def compare_state(
    built: BuiltModel,
    topology: Topology,
    state: State,
    tree: NumericModel,
    closed: ClosedChainNumeric | None,
    out: Comparison,
    prefix: str = "",
) -> None:
    """Add the differences of every compared output at one state."""
    F, p = built.functions, [par.default for par in topology.parameters]
    q, qd, tau = state
    out.add(prefix + "M (tree)", F["mass_matrix"](q, p).full(), tree.mass_matrix(q))
    out.add(prefix + "C (tree)", F["bias"](q, qd, p).full().ravel(), tree.bias_forces(q, qd))
    if closed is None:
        out.add(prefix + "J (tips)", F["jacobian"](q, p).full(), tree.tip_jacobian(q))
    qdd = F["fd"](q, qd, tau, p).full().ravel()
    if topology.contact_names:
        contact_rates = F["position_rates"](q, qd, p).full().ravel()[len(qd) :]
        out.add(prefix + "contact-point rates", contact_rates, tree.contact_rates(q, qd))
        forces = F["contact_forces"](q, qd, tau, p)[0].full()
        reference = (closed or tree).contact_forces(q, qd, tau)
        determinate = ~np.isnan(forces)  # NaN: a self-stress leaves it indeterminate
        out.add(prefix + "contact forces", forces[determinate], reference[determinate])
    if closed is None:
        out.add(prefix + "qdd", qdd, tree.forward_dynamics(q, qd, tau))
        return
    qdd_ref, _, welded = closed.forward_dynamics_welded(q, qd, tau)
    out.add(prefix + "qdd", qdd, qdd_ref)
    wrenches = F["grasp_wrenches"](q, qd, tau, p).full().T
    J = closed.tree.tip_jacobian(q)
    out.add(prefix + "J^T F (grasp forces)", _grasp_joint_forces(topology, J, wrenches),
            _grasp_joint_forces(topology, J, welded))  # fmt: skip
    report = built.closure
    if report is not None and not report.redundant:
        out.add(prefix + "grasp wrenches", wrenches, welded)
    out.add(
        prefix + "closure residual",
        F["closure"](q, p)[0].full().ravel(),
        closed.closure_residual(q),
    )


def validate(
    topology: Topology, built: BuiltModel, states: int = 20, duration: float = 0.5, seed: int = 0
) -> Comparison:
    """Differences between the generated model and the numerical solution."""
    tree = NumericModel(loads_welded_to_carriers(topology))
    closed = ClosedChainNumeric(topology) if topology.loads else None
    out = Comparison()
    for state in _random_states(topology, closed, states, seed):
        compare_state(built, topology, state, tree, closed, out)
    q0, qd0, tau = next(_random_states(topology, closed, 1, seed + 1))
    p = [par.default for par in topology.parameters]
    n = len(q0)
    for x in _rk4_trajectory(
        built.functions["ode"],
        np.concatenate([q0, qd0]),
        tau,
        p,
        duration,
        steps=int(duration * 2000),
        project=ClosureProjection(built.functions["closure"], p) if closed else None,
    )[:: max(1, int(duration * 200))]:
        compare_state(built, topology, (x[:n], x[n:], tau), tree, closed, out, "trajectory: ")
    return out
