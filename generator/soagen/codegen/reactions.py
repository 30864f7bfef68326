"""A closed chain's expressions and every model's support forces: rows, six steps, wrenches.

The closure and pseudo-joint rows with their rank (:mod:`soagen.dynamics.analysis`), the
six-step constrained dynamics (paper 000), the dependent/independent partition and the
velocity map (paper 001 (16)-(21)), and the reaction forces of every model (grasp and base
wrenches, pseudo-joint torques, contact forces), NaN where a self-stress leaves them
indeterminate. Forces N, moments N m, world axes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from soagen.codegen.symbolic import Progress, SymbolicModel
from soagen.dynamics.algebra import Mat, pick
from soagen.dynamics.analysis import (
    RANK_TOL,
    Partition,
    RankReport,
    assembler,
    choose_partition,
    closure_rank,
)
from soagen.dynamics.constraints import (
    base_wrenches,
    closure_operators,
    constrained_forward_dynamics,
    contact_forces,
    grasp_wrenches,
    tip_constraint_wrenches,
    with_pseudo_locks,
)
from soagen.dynamics.forces import element_point_forces
from soagen.model.topology import Topology


@dataclass(frozen=True)
class LoopData:
    """What the reaction forces of a closed chain need from its closure analysis."""

    lam: Mat
    """The multipliers of all rows (locks first), as expressions of the state."""
    n_locks: int
    arm_index: dict[str, int]
    report: RankReport
    G: ca.Function
    """G(q, p) over all rows (locks and closure)."""


def reaction_forces(
    model: SymbolicModel, exprs: dict[str, Mat], qdd: Mat, loops: LoopData | None = None
) -> None:
    """The constraint and support forces at the tree accelerations qdd.

    F_grasp and T_pseudo (closed chains), F_base (every arm), F_contact and F_contact_total
    (rolling wheels). T_pseudo = -lambda_lock, the torque holding each pseudo joint (paper
    000 (15)-(17)). In a closed chain they depend on the multipliers lambda; a self-stress s
    (G^T s = 0) moves lambda without moving qdd, so an entry whose dependence on lambda has
    a component along s is indeterminate: it is NaN in the generated function and named in
    ``exprs["indeterminate"]`` (checked at the analysis' consistent configurations).
    """
    alg, topology, tree = model.alg, model.topology, model.tree
    external = element_point_forces(alg, topology, tree, model.tau, model.env)
    lam = ca.SX.sym("lam", loops.lam.shape[0] if loops else 0)
    F_t = None
    outputs: dict[str, Mat] = {}
    if loops:  # the particular solution (redundant rows carry none), masked below
        lam_closure = lam[loops.n_locks :, :]
        outputs["F_grasp"] = grasp_wrenches(
            alg, tree, model.env, loops.arm_index, model.qdd_tree, lam_closure, external
        )
        F_t = tip_constraint_wrenches(alg, tree, model.env, loops.arm_index, lam_closure)
    F_base = base_wrenches(alg, tree, model.qdd_tree, F_t, external)
    outputs["F_base"] = alg.horzcat(F_base)
    if loops:
        outputs["T_pseudo"] = -lam[: loops.n_locks, :]
    if topology.contact_names:
        outputs["F_contact"] = contact_forces(alg, tree, F_base)
        wheels = [F[3:6, :] for arm, F in zip(tree.arms, F_base, strict=True) if arm.arm.rolling]
        outputs["F_contact_total"] = sum(wheels[1:], wheels[0])
    labels = _reaction_labels(topology, list(outputs))
    names, flat = list(outputs), ca.vertcat(*(ca.vec(outputs[k]) for k in outputs))
    masked = [flat[i] for i in range(flat.shape[0])]
    indeterminate: list[str] = []
    if loops:
        B = ca.Function("B", [model.q, model.p], [ca.jacobian(flat, lam)])
        for i in _indeterminate_entries(B, loops, topology):
            masked[i] = ca.SX(np.nan)
            indeterminate.append(labels[i])
        masked = ca.substitute(
            masked, [lam, model.qdd], [loops.lam, pick(alg, qdd, rows=topology.state_dofs)]
        )
    else:
        masked = ca.substitute(masked, [model.qdd], [pick(alg, qdd, rows=topology.state_dofs)])
    k = 0
    for key in names:
        rows, cols = outputs[key].shape
        exprs[key] = ca.reshape(ca.vertcat(*masked[k : k + rows * cols]), rows, cols)
        k += rows * cols
    exprs["indeterminate"] = indeterminate


def _reaction_labels(topology: Topology, keys: list[str]) -> list[str]:
    """Names of the entries of vec(output) for the outputs ``keys``, in order."""
    wheels = [arm.name for arm in topology.arms if arm.rolling]
    grasp_axes = ("tx", "ty", "tz", "fx", "fy", "fz")
    names = {
        "F_grasp": [
            f"F_grasp.{load.name}.{grasp.arm}.{c}"
            for load in topology.loads
            for grasp in load.grasps
            for c in grasp_axes
        ],
        "F_base": [f"F_base.{arm.name}.{c}" for arm in topology.arms for c in grasp_axes],
        "T_pseudo": [f"T_pseudo.{topology.dof_names[k]}" for k in topology.pseudo_dofs],
        "F_contact": [
            f"F_contact.{w}.{c}" for w in wheels for c in ("longitudinal", "lateral", "normal")
        ],
        "F_contact_total": [f"F_contact_total.{c}" for c in ("x", "y", "z")],
    }
    return [label for key in keys for label in names[key]]


def _indeterminate_entries(B: ca.Function, loops: LoopData, topology: Topology) -> list[int]:
    """Entries i with (B s)_i != 0 for a self-stress s at any of the analysis' poses."""
    report = loops.report
    if report.rank == report.n_rows:
        return []
    defaults = [par.default for par in topology.parameters]
    flags: set[int] = set()
    for q in report.poses:
        u, _, _ = np.linalg.svd(loops.G(q, defaults).full())
        S = u[:, report.rank :]
        Bq = B(q, defaults).full()
        effect = np.abs(Bq @ S).max(axis=1)
        scale = max(1.0, float(np.abs(Bq).max()))
        flags |= {int(i) for i in np.flatnonzero(effect > RANK_TOL * scale)}
    return sorted(flags)


def independent_coordinates(
    model: SymbolicModel,
    exprs: dict[str, Mat],
    report: RankReport,
    assemble: Callable[[np.ndarray], np.ndarray],
) -> Partition:
    """Partition q at the assembled rest pose; the state-space model in q_ind (001 (17)).

    qd = N qd_ind with N[ind] = I and N[dep] = -E_dep^-1 E_ind (``velocity_map``);
    ``ode_ind`` (x_ind = [q; qd_ind], x_ind' = [q_dot(N qd_ind); qdd_ind(q, N qd_ind)])
    calls it and ``fd``. Positions of all joints are kept in the state; the runtime holds
    the dependent ones on the closure by Newton projection.
    """
    alg, topology = model.alg, model.topology
    n_locks = len(topology.pseudo_dofs)
    kept = [r - n_locks for r in report.rows if r >= n_locks]
    G = pick(alg, exprs["closure_G"], rows=kept)
    defaults = [par.default for par in topology.parameters]
    q_nominal = assemble(np.zeros(len(topology.position_names)))
    G_nominal = ca.Function("G", [model.q, model.p], [G])(q_nominal, defaults).full()
    part = choose_partition(G_nominal, topology.state_names, topology.independent)
    ind, dep = list(part.independent), list(part.dependent)
    N = ca.SX.zeros(len(topology.state_dofs), len(ind))
    for i, k in enumerate(ind):
        N[k, i] = 1
    if dep:
        N_dep = -alg.solve_regular(pick(alg, G, cols=dep), pick(alg, G, cols=ind))
        for i, k in enumerate(dep):
            N[k, :] = N_dep[i, :]  # (17) qd_dep = -E_dep^-1 E_ind qd_ind
    exprs["N"] = N
    return part


def closed_chain_expressions(
    model: SymbolicModel, exprs: dict[str, Mat], progress: Progress | None
) -> tuple[RankReport, Callable[[np.ndarray], np.ndarray]]:
    """Closure and pseudo-joint rows and their rank; six-step dynamics; wrenches; torques."""
    alg, topology = model.alg, model.topology
    index = {arm.name: i for i, arm in enumerate(topology.arms)}
    if progress:
        progress("closure constraints")
    closure = closure_operators(alg, model.tree, model.env, index)
    n_locks = len(topology.pseudo_dofs)
    rows = with_pseudo_locks(alg, closure, topology.pseudo_dofs, topology.dof_names, topology.nv)
    defaults = [par.default for par in topology.parameters]
    residual = ca.Function("residual", [model.q, model.p], [closure.residual])
    assemble = assembler(residual, defaults)
    G = ca.Function("G", [model.q, model.p], [rows.G])
    alignment = ca.Function("alignment", [model.q, model.p], [closure.alignment])
    report = closure_rank(
        assemble,
        G,
        len(topology.position_names),
        rows.labels,
        defaults,
        n_locks,
        alignment=alignment,
    )
    if progress:
        progress(f"closure rank {report.rank} of {report.n_rows} rows; six-step dynamics")
    exprs["qdd_free"] = exprs["qdd"]
    qdd, lam = constrained_forward_dynamics(
        alg, model.tree, exprs["T_tree"], exprs["qdd_tree"], rows, report.rows
    )
    exprs["qdd"] = pick(alg, qdd, rows=topology.state_dofs)
    reaction_forces(model, exprs, qdd, LoopData(lam, n_locks, index, report, G))
    exprs["closure_residual"] = closure.residual
    exprs["closure_G"] = pick(alg, closure.G, cols=topology.state_dofs)
    return report, assemble
