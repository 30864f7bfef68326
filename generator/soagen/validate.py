"""Compare a generated model with the independent numerical solution of the same system.

Trees: soagen.reference.numeric (numpy Featherstone). Closed chains:
soagen.reference.numeric_closure (a KKT
least-squares solve over all joints with each load as a free body). Neither shares code
with the symbolic path beyond the parsed topology. Checked at random consistent states
and along a simulated trajectory of the generated ``ode``.

Compared: M, C, J (trees), qdd, contact-point rates and forces, base wrenches,
pseudo-joint torques, grasp wrenches (and their joint-space effect where all are
determinate) and the closure residual. A non-finite value on either side fails (never
counts as 0); the reaction entries the model names indeterminate
(``BuiltModel.indeterminate``) must be NaN and every other one finite; each named one
must be moved by a self-stress of the reference at some compared state, and every entry
a reference self-stress moves must be named. A reference that cannot assemble the
closure is a failed ``assembly`` row.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from soagen.codegen.build import BuiltModel
from soagen.model.expressions import evaluate_float
from soagen.model.topology import (
    Attachment,
    ForceElement,
    Grasp,
    Inertia,
    Joint,
    Link,
    Placement,
    Topology,
)
from soagen.reference.closure_kinematics import AssemblyError
from soagen.reference.numeric import NumericModel
from soagen.reference.numeric_closure import ClosedChainNumeric
from soagen.runtime.integrate import ClosureProjection
from soagen.runtime.model import rk4_step

State = tuple[np.ndarray, np.ndarray, np.ndarray]


@dataclass
class Comparison:
    """Largest differences per output: absolute, and relative to the reference's size.

    NaN-safe: a non-finite value on either side, a shape mismatch or a wrong set of
    indeterminate entries makes the output's differences infinite (a failure at any
    tolerance) and records why in ``problems``. Entries named indeterminate on purpose
    (``add``'s ``indeterminate`` mask) must be NaN in the generated model and are not
    compared; every other entry must be finite on both sides.
    """

    rows: dict[str, tuple[float, float]] = field(default_factory=dict)
    problems: dict[str, str] = field(default_factory=dict)
    """The first reason an output failed outright (non-finite, shape, indeterminacy)."""
    self_stressed: dict[str, np.ndarray] = field(default_factory=dict)
    """Per output, the entries the reference found moved by a self-stress at some state."""

    def _record(self, name: str, diff: float, rel: float) -> None:
        diff = math.inf if math.isnan(diff) else diff
        rel = math.inf if math.isnan(rel) else rel
        old = self.rows.get(name, (0.0, 0.0))
        self.rows[name] = (max(old[0], diff), max(old[1], rel))

    def fail(self, name: str, reason: str) -> None:
        """Mark ``name`` failed (infinite difference) for ``reason``."""
        self._record(name, math.inf, math.inf)
        self.problems.setdefault(name, reason)

    def add(
        self,
        name: str,
        actual: np.ndarray,
        expected: np.ndarray,
        indeterminate: np.ndarray | None = None,
    ) -> None:
        """Compare ``actual`` (generated) with ``expected`` (reference), entry by entry.

        ``indeterminate`` (boolean, ``actual``'s shape): the entries the model names
        indeterminate; exactly those must be NaN in ``actual``.
        """
        actual, expected = np.asarray(actual, float), np.asarray(expected, float)
        if actual.shape != expected.shape:
            self.fail(name, f"shape {actual.shape} != reference {expected.shape}")
            return
        mask = np.zeros(actual.shape, bool) if indeterminate is None else indeterminate
        if not np.isnan(actual[mask]).all():
            self.fail(name, "an entry named indeterminate is not NaN in the model")
            return
        actual, expected = actual[~mask], expected[~mask]
        if not np.isfinite(actual).all():
            self.fail(name, "non-finite value in the generated model")
            return
        if not np.isfinite(expected).all():
            self.fail(name, "non-finite value in the reference")
            return
        diff = float(np.abs(actual - expected).max()) if expected.size else 0.0
        rel = diff / max(1.0, float(np.abs(expected).max()) if expected.size else 1.0)
        self._record(name, diff, rel)

    def note_self_stressed(
        self, name: str, moved: np.ndarray, indeterminate: np.ndarray | None
    ) -> None:
        """Entries the reference finds changed by a self-stress at one state (``moved``).

        Each must be named indeterminate by the model (else the model prints one value of
        a force that has none); :meth:`check_indeterminate` later checks the converse.
        """
        mask = np.zeros(moved.shape, bool) if indeterminate is None else indeterminate
        if (moved & ~mask).any():
            self.fail(name, "an entry a self-stress changes is not named indeterminate")
        seen = self.self_stressed.get(name, np.zeros(moved.shape, bool))
        self.self_stressed[name] = seen | moved

    def check_indeterminate(self, name: str, indeterminate: np.ndarray) -> None:
        """Every entry the model names indeterminate was moved by a self-stress somewhere."""
        seen = self.self_stressed.get(name, np.zeros(indeterminate.shape, bool))
        if (indeterminate & ~seen).any():
            self.fail(name, "an entry named indeterminate is determinate in the reference")

    def worst(self) -> float:
        """The largest relative difference (inf if an output failed outright)."""
        return max((rel for _, rel in self.rows.values()), default=0.0)

    def failed(self, tol: float) -> bool:
        """Whether any output exceeds ``tol`` (or failed outright)."""
        return not all(rel <= tol for _, rel in self.rows.values())

    def table(self, tol: float) -> str:
        """Text table: output, max abs difference, max relative difference, verdict."""
        lines = [f"{'output':28s} {'max |diff|':>12s} {'max rel':>10s}  (tol {tol:.0e})"]
        for name, (diff, rel) in self.rows.items():
            verdict = "ok" if rel <= tol else "FAIL"
            why = f" ({self.problems[name]})" if name in self.problems else ""
            lines.append(f"{name:28s} {diff:12.3e} {rel:10.2e}  {verdict}{why}")
        return "\n".join(lines)


def indeterminate_masks(built: BuiltModel, topology: Topology) -> dict[str, np.ndarray]:
    """The entries ``built.indeterminate`` names, as masks of the reaction outputs.

    Keys ``base_wrenches`` (6 x arms), ``contact_forces`` (3 x wheels),
    ``grasp_wrenches`` (6 x grasps) and ``pseudo_torques`` (pseudo joints), in the
    functions' shapes. A name of none of them is a ValueError (it would be checked
    nowhere).
    """
    named = set(built.indeterminate)
    arms = [arm.name for arm in topology.arms]
    wheels = [arm.name for arm in topology.arms if arm.rolling]
    grasps = [f"{load.name}.{g.arm}" for load in topology.loads for g in load.grasps]
    wrench = ("tx", "ty", "tz", "fx", "fy", "fz")
    contact = ("longitudinal", "lateral", "normal")
    pseudo = [topology.dof_names[k] for k in topology.pseudo_dofs]
    labels = {
        "base_wrenches": [[f"F_base.{a}.{c}" for a in arms] for c in wrench],
        "contact_forces": [[f"F_contact.{w}.{c}" for w in wheels] for c in contact],
        "grasp_wrenches": [[f"F_grasp.{g}.{c}" for g in grasps] for c in wrench],
        "pseudo_torques": [f"T_pseudo.{d}" for d in pseudo],
    }
    masks = {
        key: np.isin(np.array(names, dtype=object), list(named)).astype(bool)
        for key, names in labels.items()
    }
    masks["contact_forces"] = masks["contact_forces"].reshape(3, len(wheels))
    masks["grasp_wrenches"] = masks["grasp_wrenches"].reshape(6, len(grasps))
    known = {str(n) for names in labels.values() for n in np.ravel(np.array(names, object))}
    unknown = named - known
    if unknown:
        raise ValueError(f"indeterminate entries validate cannot check: {sorted(unknown)}")
    return masks


def loads_welded_to_carriers(topology: Topology) -> Topology:
    """The tree the generated M, C, J describe: each load's shares welded to their tips.

    A grasp with a share s of its load gets a fixed last link at its tip frame with s of
    the load's mass and inertia (centre of mass and inertia expressed in the tip frame);
    by default the first grasp's arm carries it all. Force elements on a load act on the
    first grasp's link. Numbers only (parameters at their defaults): this is
    reference-side code for comparisons.
    """
    from soagen.reference.spatial_np import rpy_matrix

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
    topology: Topology,
    ref: ClosedChainNumeric | None,
    n: int,
    seed: int,
    self_stresses: int | None = None,
) -> Iterator[State]:
    """``n`` random states, consistent ones (the reference's projection) for closed chains.

    ``self_stresses``: the number of redundant closure rows the model was generated for.
    A projection that lands on another assembly mode of the loop (a pose where the
    reference finds a different number, e.g. an isolated closed pose of a Bricard
    linkage far from the mobile branch) is not the model's mechanism: that start is
    replaced by the next random one (up to 10 n starts, then AssemblyError).
    """
    rng = np.random.default_rng(seed)
    n_q, n_v = len(topology.position_names), len(topology.state_dofs)
    made = 0
    for _ in range(10 * n):
        if made == n:
            return
        q, qd = rng.uniform(-0.3, 0.3, n_q), rng.normal(size=n_v)
        tau = rng.normal(size=len(topology.input_names))
        if ref is not None:
            q, qd = ref.project_consistent(q, qd)
            found = ref.n_constraints - ref.constraint_rank(q)
            if self_stresses is not None and found != self_stresses:
                continue
        made += 1
        yield q, qd, tau
    if made < n:
        raise AssemblyError(
            f"only {made} of {n} random starts assembled on the model's branch of the loop "
            f"({self_stresses} self-stresses)"
        )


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
        if not np.isfinite(x).all():  # stop at the first non-finite state (and keep it)
            out.append(x)
            break
        out.append(x if project is None else project(x)[0])
    return out


def _grasp_joint_forces(topology: Topology, J: np.ndarray, wrenches: np.ndarray) -> np.ndarray:
    """Sum over grasps of J_arm^T F_grasp: what the grasp wrenches do to the joints."""
    arm = {a.name: i for i, a in enumerate(topology.arms)}
    grasp_arm = [arm[g.arm] for load in topology.loads for g in load.grasps]
    return sum(J[6 * a : 6 * a + 6].T @ wrenches[i] for i, a in enumerate(grasp_arm))


def _moved(effects: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Entries a self-stress changes: ``effects`` (n_self, *shape) above round-off."""
    if not effects.size:
        return np.zeros(shape, bool)
    scale = max(1.0, float(np.abs(effects).max()))
    return np.abs(effects).max(axis=0) > SELF_STRESS_TOL * scale


SELF_STRESS_TOL = 1e-9
"""Relative size above which a self-stress's effect on a reaction entry counts."""


def _compare_slip_tires(
    F: dict[str, ca.Function],
    p: list[float],
    state: State,
    tree: NumericModel,
    out: Comparison,
    prefix: str,
) -> None:
    """A slip-tired model's q_dot (the patches' sliding) and tire_slip against the reference."""
    q, qd, _ = state
    q_dot = F["position_rates"](q, qd, p).full().ravel()
    out.add(prefix + "position rates (sliding)", q_dot, tree.position_rates(q, qd))
    states = [s for s in tree.tire_states(q, qd) if s is not None]
    got = F["tire_slip"](q, qd, p)
    reference = {
        "F_tire": np.array([s.force for s in states]).T,
        "slip": np.array([s.slip for s in states]).T,
        "v_slide": np.array([s.slide for s in states]).T,
        "P_slide": np.array([[s.P_slide for s in states]]),
        "P_deflection": np.array([[s.P_deflection for s in states]]),
    }
    for (name, value), key in zip(reference.items(), range(5), strict=True):
        out.add(prefix + f"tire_slip {name}", got[key].full(), value)


def compare_state(
    built: BuiltModel,
    topology: Topology,
    state: State,
    tree: NumericModel,
    closed: ClosedChainNumeric | None,
    out: Comparison,
    prefix: str = "",
    masks: dict[str, np.ndarray] | None = None,
) -> None:
    """Add the differences of every compared output at one state.

    ``masks``: :func:`indeterminate_masks` (computed here if None).
    """
    F, p = built.functions, [par.default for par in topology.parameters]
    masks = indeterminate_masks(built, topology) if masks is None else masks
    q, qd, tau = state
    out.add(prefix + "M (tree)", F["mass_matrix"](q, p).full(), tree.mass_matrix(q))
    out.add(prefix + "C (tree)", F["bias"](q, qd, p).full().ravel(), tree.bias_forces(q, qd))
    if closed is None:
        out.add(prefix + "J (tips)", F["jacobian"](q, p).full(), tree.tip_jacobian(q))
    qdd = F["fd"](q, qd, tau, p).full().ravel()
    if topology.contact_names:
        contact_rates = F["position_rates"](q, qd, p).full().ravel()[len(qd) :]
        out.add(prefix + "contact-point rates", contact_rates, tree.contact_rates(q, qd))
        if topology.slip_arms:
            _compare_slip_tires(F, p, state, tree, out, prefix)
        forces = F["contact_forces"](q, qd, tau, p)[0].full()
        reference = (closed or tree).contact_forces(q, qd, tau)
        mask = masks["contact_forces"]
        out.add(prefix + "contact forces", forces, reference, mask)
        if closed is not None:
            moved = _moved(closed.contact_force_self_stresses(q), mask.shape)
            out.note_self_stressed("contact forces", moved, mask)
    mask = masks["base_wrenches"]
    base = F["base_wrenches"](q, qd, tau, p).full()
    out.add(prefix + "base wrenches", base, (closed or tree).base_wrenches(q, qd, tau), mask)
    if closed is not None:
        moved = _moved(closed.base_wrench_self_stresses(q), mask.shape)
        out.note_self_stressed("base wrenches", moved, mask)
    if closed is None:
        out.add(prefix + "qdd", qdd, tree.forward_dynamics(q, qd, tau))
        return
    qdd_ref, _, welded = closed.forward_dynamics_welded(q, qd, tau)
    out.add(prefix + "qdd", qdd, qdd_ref)
    wrenches = F["grasp_wrenches"](q, qd, tau, p).full().T
    if topology.pseudo_dofs:
        mask = masks["pseudo_torques"]
        torques = F["pseudo_torques"](q, qd, tau, p).full().ravel()
        out.add(prefix + "pseudo-joint torques", torques, closed.pseudo_joint_torques(q, qd, tau),
                mask)  # fmt: skip
        moved = _moved(closed.pseudo_torque_self_stresses(q), mask.shape)
        out.note_self_stressed("pseudo-joint torques", moved, mask)
    mask = masks["grasp_wrenches"]
    if not mask.any():  # with indeterminate entries the qdd and wrench rows check them
        J = closed.tree.tip_jacobian(q)
        out.add(prefix + "J^T F (grasp forces)", _grasp_joint_forces(topology, J, wrenches),
                _grasp_joint_forces(topology, J, welded))  # fmt: skip
    out.add(prefix + "grasp wrenches", wrenches.T, welded.T, mask)
    stresses = closed.self_stresses(q)
    effects = stresses.T.reshape(-1, *mask.shape[::-1]).transpose(0, 2, 1)
    out.note_self_stressed("grasp wrenches", _moved(effects, mask.shape), mask)
    out.add(
        prefix + "closure residual",
        F["closure"](q, p)[0].full().ravel(),
        closed.closure_residual(q),
    )


def validate(
    topology: Topology, built: BuiltModel, states: int = 20, duration: float = 0.5, seed: int = 0
) -> Comparison:
    """Differences between the generated model and the numerical solution.

    A reference that cannot assemble the closure from any start is a failed
    ``assembly`` row (not an exception).
    """
    tree = NumericModel(loads_welded_to_carriers(topology))
    closed = ClosedChainNumeric(topology) if topology.loads else None
    out = Comparison()
    try:
        masks = indeterminate_masks(built, topology)
    except ValueError as exc:  # named entries no comparison covers: refused, not skipped
        out.fail("indeterminate entries", str(exc))
        return out
    report = built.closure
    stresses = report.n_rows - report.rank if closed is not None and report else None
    try:
        random_states = list(_random_states(topology, closed, states, seed, stresses))
        q0, qd0, tau = next(_random_states(topology, closed, 1, seed + 1, stresses))
    except AssemblyError as exc:
        out.fail("assembly", str(exc))
        return out
    for state in random_states:
        compare_state(built, topology, state, tree, closed, out, masks=masks)
    p = [par.default for par in topology.parameters]
    n = len(q0)
    try:
        trajectory = _rk4_trajectory(
            built.functions["ode"],
            np.concatenate([q0, qd0]),
            tau,
            p,
            duration,
            steps=int(duration * 2000),
            project=ClosureProjection(built.functions["closure"], p) if closed else None,
        )
    except (RuntimeError, np.linalg.LinAlgError) as exc:  # the projection did not converge
        out.fail("trajectory", f"the closure projection failed: {exc}".splitlines()[0])
        trajectory = []
    if trajectory and not np.isfinite(trajectory[-1]).all():
        out.fail("trajectory", "the generated ode gave a non-finite state")
        trajectory = trajectory[:-1]
    for x in trajectory[:: max(1, int(duration * 200))]:
        compare_state(
            built, topology, (x[:n], x[n:], tau), tree, closed, out, "trajectory: ", masks
        )
    if closed is not None:
        checked = ["base_wrenches", "grasp_wrenches"]
        checked += ["pseudo_torques"] if topology.pseudo_dofs else []
        checked += ["contact_forces"] if topology.contact_names else []
        for key in checked:
            name = "pseudo-joint torques" if key == "pseudo_torques" else key.replace("_", " ")
            out.check_indeterminate(name, masks[key])
    return out
