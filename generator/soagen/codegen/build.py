"""Stage 5: the model's named CasADi Functions (state space and outputs).

Every function takes named inputs ``q`` (joint positions), ``qd`` (joint velocities),
``tau`` (actuator inputs, in the order of the actuated DOF) and ``p`` (parameters, in the
order of the topology's ``parameters``), and returns named outputs, so that MPC code can
use them without soagen. The state is x = [q; qd], the input u = tau. q holds the joint
positions and, for rolling bases, the contact points' ground coordinates, which have no
velocity of their own: q_dot = [qd; N_c(q) qd].
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from soagen.codegen.split import split_function
from soagen.dynamics import tree as td
from soagen.dynamics.algebra import Algebra, CasadiSX, Mat, pick
from soagen.dynamics.analysis import (
    RANK_TOL,
    Partition,
    RankReport,
    assembler,
    check_mass_matrix,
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
from soagen.dynamics.forces import element_joint_forces, element_point_forces, element_potential
from soagen.model.expressions import Expr
from soagen.model.topology import Topology

Progress = Callable[[str], None]


@dataclass
class SymbolicModel:
    """The symbolic inputs of a model and its expressions, for either back end."""

    topology: Topology
    alg: Algebra
    q: Mat
    qd: Mat
    qdd: Mat
    tau: Mat
    p: Mat
    env: dict[str, object]
    tree: td.TreeOperators
    q_tree: Mat
    qd_tree: Mat
    qdd_tree: Mat
    exprs: dict[str, Mat] = field(default_factory=dict)


def tree_coordinates(alg: Algebra, topology: Topology, x: Mat) -> Mat:
    """The tree's coordinates from state entries ``x``: pseudo joints held at zero."""
    values: list[object] = [alg.constant(0.0)] * topology.nv
    for i, k in enumerate(topology.state_dofs):
        values[k] = x[i]
    return alg.matrix([[v] for v in values])


def symbolic_model(topology: Topology, alg: Algebra) -> SymbolicModel:
    """Symbols for q, qd, qdd, tau, p and the tree operators at that state.

    qd, qdd are the real joints' rates (``topology.state_names``); q holds their positions
    and then the rolling contacts' ground points (``topology.position_names``). The tree
    is built on the tree coordinates, where pseudo joints are held at zero.
    """
    names = topology.state_names
    q = alg.symbols("q", topology.position_names)
    qd = alg.symbols("qd", [f"{n}_d" for n in names])
    qdd = alg.symbols("qdd", [f"{n}_dd" for n in names])
    tau = alg.symbols("tau", topology.input_names)
    p = alg.symbols("p", [par.name for par in topology.parameters])
    env = {par.name: p[i] for i, par in enumerate(topology.parameters)}
    n = len(names)
    q_t, qd_t, qdd_t = (tree_coordinates(alg, topology, x) for x in (q, qd, qdd))
    contacts = pick(alg, q, rows=range(n, q.shape[0])) if topology.contact_names else None
    tree = td.tree_operators(alg, topology, q_t, qd_t, env, contacts)
    return SymbolicModel(topology, alg, q, qd, qdd, tau, p, env, tree, q_t, qd_t, qdd_t)


def position_rates(model: SymbolicModel) -> Mat:
    """q_dot = [qd; P_dot of each rolling contact (x, y)]: the kinematic ODE of q."""
    rates = [op.P_dot[0:2, :] for op in model.tree.links if op.P_dot is not None]
    return model.alg.vertcat([model.qd, *rates])


def applied_forces(model: SymbolicModel) -> Mat:
    """T (tree coordinates): joint inputs, springs and dampers, and force elements."""
    alg, t = model.alg, model.topology
    lifts = td.terrain_lifts(alg, model.tree, model.env)
    T = td.joint_forces(alg, t, model.q_tree, model.qd_tree, model.tau, model.env, lifts)
    return T + element_joint_forces(alg, t, model.tree, model.tau, model.env)


def tree_expressions(model: SymbolicModel, progress: Progress | None = None) -> dict[str, Mat]:
    """The tree-dynamics quantities, as expressions of (q, qd, qdd, tau, p).

    ``*_tree`` entries are over the tree coordinates (pseudo joints included); the others
    over the real joints q.
    """
    alg, t, tree = model.alg, model.topology, model.tree
    say = progress or (lambda _msg: None)
    s = t.state_dofs
    T = applied_forces(model)
    say("mass matrix (composite bodies)")
    M = td.mass_matrix(alg, tree)
    say("bias forces (recursive Newton-Euler)")
    C = td.bias_forces(alg, tree)
    say("forward dynamics (articulated body)")
    out: dict[str, Mat] = {"T_tree": T, "qdd_tree": td.forward_dynamics_aba(alg, tree, T)}
    out["qdd"] = pick(alg, out["qdd_tree"], rows=s)
    out["M_tree"], out["C_tree"] = M, C
    out["M"], out["C"], out["T"] = pick(alg, M, s, s), pick(alg, C, s), pick(alg, T, s)
    say("inverse dynamics")
    out["T_id"] = pick(alg, td.inverse_dynamics(alg, tree, model.qdd_tree), rows=s)
    say("tip Jacobians and kinematics")
    out["J"] = pick(alg, td.tip_jacobian(alg, tree), cols=s)
    out["V_tip"] = alg.vertcat([arm.V_tip for arm in tree.arms])
    out["p_links"] = alg.horzcat([op.p for arm in tree.arms for op in arm.links])
    out["R_links"] = alg.horzcat([op.R for arm in tree.arms for op in arm.links])
    out["p_tips"] = alg.horzcat([arm.p_tip for arm in tree.arms])
    out["R_tips"] = alg.horzcat([arm.R_tip for arm in tree.arms])
    loads = tree.loads
    out["p_loads"] = alg.horzcat([ld.p for ld in loads]) if loads else alg.zeros(3, 0)
    out["R_loads"] = alg.horzcat([ld.R for ld in loads]) if loads else alg.zeros(3, 0)
    out["E_kin"] = td.kinetic_energy(alg, tree)
    out["E_pot"] = td.potential_energy(alg, t, tree, model.q_tree, model.env) + element_potential(
        alg, t, tree, model.env
    )
    model.exprs.update(out)
    return out


@dataclass(frozen=True)
class FunctionSpec:
    """A generated function: named inputs, named outputs (each from an expression key)."""

    name: str
    inputs: tuple[str, ...]
    outputs: tuple[tuple[str, str], ...]
    doc: str
    models: str = "all"
    """Which models have it: ``all``, ``tree`` (no loops), ``closed`` (loops or pseudo
    joints) or ``rolling`` (with rolling bases)."""
    via: str = ""
    """A function this one calls instead of holding its own copy of the dynamics (so the
    generated C holds each expression graph once); "" for a function of its own."""

    def applies(self, topology: Topology) -> bool:
        """Whether a model of ``topology`` has this function."""
        return {
            "all": True,
            "tree": not topology.closed,
            "closed": topology.closed,
            "rolling": bool(topology.contact_names),
            "outputs": bool(topology.outputs),
        }[self.models]

    @property
    def output_names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.outputs)


def _same(*names: str) -> tuple[tuple[str, str], ...]:
    return tuple((n, n) for n in names)


FUNCTION_SPECS: tuple[FunctionSpec, ...] = (
    FunctionSpec(
        "ode",
        ("x", "u", "p"),
        (("xdot", "xdot"),),
        "state derivative [q_dot; qdd] of x = [q; qd] under inputs u = tau (q_dot = qd, then "
        "the rolling contact points' ground velocities); calls position_rates and fd",
        via="fd",
    ),
    FunctionSpec(
        "position_rates",
        ("q", "qd", "p"),
        (("q_dot", "q_dot"),),
        "q_dot = [qd; ground velocity (x, y) of each rolling contact point]",
    ),
    FunctionSpec(
        "reactions",
        ("q", "qd", "tau", "p"),
        (),
        "the accelerations and every constraint and support force at once (the outputs "
        "of fd, grasp_wrenches, pseudo_torques, base_wrenches, contact_forces that the "
        "model has); with loops those call it",
        models="closed",
    ),
    FunctionSpec(
        "reactions",
        ("q", "qd", "tau", "p"),
        (),
        "the accelerations and the support forces at once (the outputs of fd, "
        "base_wrenches, contact_forces); those but fd call it",
        models="tree",
    ),
    FunctionSpec(
        "fd",
        ("q", "qd", "tau", "p"),
        (("qdd", "qdd"),),
        "forward dynamics: the six-step constrained dynamics of paper 000 (steps 1-6); "
        "calls reactions (the reaction forces cost 5-11 % more operations, and the C holds "
        "the dynamics once)",
        models="closed",
        via="reactions",
    ),
    FunctionSpec(
        "fd",
        ("q", "qd", "tau", "p"),
        (("qdd", "qdd"),),
        "forward dynamics: articulated-body recursion (paper 000 eqs. 1-6)",
        models="tree",
    ),
    FunctionSpec(
        "fd_free",
        ("q", "qd", "tau", "p"),
        (("qdd", "qdd_free"),),
        "step 1: accelerations with the loops cut (loads carried by their first grasp)",
        models="closed",
    ),
    FunctionSpec(
        "grasp_wrenches",
        ("q", "qd", "tau", "p"),
        _same("F_grasp"),
        "wrench [torque; force] each grasping tip applies to its load, world axes, at the "
        "tip point; one column per grasp in topology order; NaN where a self-stress leaves it "
        "indeterminate (model.json: indeterminate)",
        models="closed",
        via="reactions",
    ),
    FunctionSpec(
        "pseudo_torques",
        ("q", "qd", "tau", "p"),
        _same("T_pseudo"),
        "torque (force) each pseudo joint must carry to stay at zero: the internal torque "
        "at that place (paper 000 eqs. 15-17)",
        models="closed",
        via="reactions",
    ),
    FunctionSpec(
        "ode_ind",
        ("x_ind", "u", "p"),
        (("xdot", "xdot"),),
        "state-space model in the independent velocities: x_ind = [q; qd_ind] (paper 001 "
        "eqs. 16-21, 42-43); valid while E_dep is regular (model.json: partition); calls "
        "velocity_map, position_rates and fd",
        models="closed",
        via="fd",
    ),
    FunctionSpec(
        "velocity_map",
        ("q", "p"),
        _same("N"),
        "qd = N qd_ind: N[ind] = I, N[dep] = -E_dep^-1 E_ind (paper 001 eq. 17)",
        models="closed",
    ),
    FunctionSpec(
        "closure",
        ("q", "p"),
        (("residual", "closure_residual"), ("G", "closure_G")),
        "closure residual (orientation, position per extra grasp) and its velocity "
        "Jacobian G: G qd = 0 on the constraint manifold",
        models="closed",
    ),
    FunctionSpec(
        "base_wrenches",
        ("q", "qd", "tau", "p"),
        _same("F_base"),
        "wrench [torque; force] each arm's base passes to its first link (at that link's "
        "origin, world axes), one column per arm; NaN where a self-stress leaves it "
        "indeterminate (model.json: indeterminate)",
        via="reactions",
    ),
    FunctionSpec(
        "contact_forces",
        ("q", "qd", "tau", "p"),
        _same("F_contact", "F_contact_total"),
        "ground force on each rolling wheel [longitudinal; lateral; normal] in its heading "
        "frame (N), one column per wheel, NaN where indeterminate; and their sum in world "
        "axes",
        models="rolling",
        via="reactions",
    ),
    FunctionSpec(
        "outputs",
        ("q", "qd", "tau", "p"),
        (("y", "y"),),
        "the topology file's derived outputs (model.json names.outputs), from the state, "
        "the parameters and the rolling contacts' forces",
        models="outputs",
        via="reactions",
    ),
    FunctionSpec(
        "fd_composite",
        ("q", "qd", "tau", "p"),
        (("qdd", "qdd"),),
        "forward dynamics, qdd = M^-1 (T - C) (paper 000 eq. 6): calls mass_matrix, bias "
        "and joint_forces and solves M qdd = T - C by LDL^T, one independent subtree at a "
        "time (the dense M^-1 would be an expression of N^3 operations)",
        models="tree",
        via="mass_matrix",
    ),
    FunctionSpec(
        "id",
        ("q", "qd", "qdd", "p"),
        (("T", "T_id"),),
        "inverse dynamics: joint forces T = M qdd + C needed for qdd",
    ),
    FunctionSpec("mass_matrix", ("q", "p"), _same("M"), "M = H^T phi^T M phi H (paper 000 eq. 5)"),
    FunctionSpec(
        "bias",
        ("q", "qd", "p"),
        _same("C"),
        "C: Coriolis, centrifugal and gravity forces (paper 000 eq. 5)",
    ),
    FunctionSpec(
        "joint_forces",
        ("q", "qd", "tau", "p"),
        _same("T"),
        "applied joint forces: inputs, springs and dampers",
    ),
    FunctionSpec(
        "jacobian",
        ("q", "p"),
        _same("J"),
        "tip Jacobians J = sigma_t phi H, 6 rows [omega; v] per arm, world axes",
    ),
    FunctionSpec(
        "kinematics",
        ("q", "qd", "p"),
        _same("p_links", "R_links", "p_tips", "R_tips", "V_tip", "p_loads", "R_loads"),
        "world poses of link frames, tips and load frames (R as 3x3 blocks side by side), "
        "tip spatial velocities [omega; v] per arm",
    ),
    FunctionSpec(
        "energy",
        ("q", "qd", "p"),
        _same("E_kin", "E_pot"),
        "kinetic and potential (gravity, joint and element springs) energy, J; constant "
        "joint torques and point forces are inputs, not potentials",
    ),
)


def operation_count(function: ca.Function) -> int:
    """Scalar operations of ``function``: the generated code's size, about its cost.

    Its own if it is an SX function, else the sum over the distinct SX functions it
    calls (each counted once; the few MX-level operations between them are not).
    """
    if function.is_a("SXFunction"):
        return int(function.n_instructions())
    called = function.find_functions(-1)
    return sum(int(f.n_instructions()) for f in called if f.is_a("SXFunction"))


@dataclass
class BuiltModel:
    """A model's functions by short name, and its closure analysis (None for trees)."""

    functions: dict[str, ca.Function]
    closure: RankReport | None
    partition: Partition | None = None
    indeterminate: tuple[str, ...] = ()
    """Support-force entries a self-stress leaves indeterminate (NaN in the functions)."""
    split_above: int = 0
    """The piece size larger SX functions were cut into (0: none were cut)."""


def casadi_functions(
    topology: Topology, progress: Progress | None = None
) -> dict[str, ca.Function]:
    """The model's named functions (see :func:`build_model`)."""
    return build_model(topology, progress).functions


def build_model(
    topology: Topology, progress: Progress | None = None, split_above: int = 0
) -> BuiltModel:
    """Build every function of :data:`FUNCTION_SPECS` that applies, with CasADi SX.

    ``split_above`` > 0 cuts each SX function of more operations into a chain of pieces
    of at most that many (:func:`soagen.codegen.split.split_function`): the same arithmetic in
    smaller C functions, which gcc compiles faster once a function is several pieces
    long, at some call overhead.
    """
    model = symbolic_model(topology, CasadiSX())
    exprs = tree_expressions(model, progress)
    exprs["q_dot"] = position_rates(model)
    inputs = {
        "q": model.q,
        "qd": model.qd,
        "qdd": model.qdd,
        "tau": model.tau,
        "p": model.p,
        "x": ca.vertcat(model.q, model.qd),
        "u": model.tau,
    }
    defaults = [par.default for par in topology.parameters]
    M_tree = ca.Function("M_tree", [model.q, model.p], [exprs["M_tree"]])
    lines = tuple(j.line for j in topology.joints for _ in range(j.nv))
    n_q = len(topology.position_names)
    check_mass_matrix(M_tree, n_q, topology.dof_names, defaults, lines)
    report, partition = (None, None)
    if topology.closed:
        report, assemble = _closed_chain_expressions(model, exprs, progress)
        partition = _independent_coordinates(model, exprs, report, assemble)
    else:
        _reaction_forces(model, exprs, exprs["qdd_tree"])
    specs = [spec for spec in FUNCTION_SPECS if spec.applies(topology)]
    built: dict[str, ca.Function] = {}
    blocks = td.components(model.tree)
    for spec in _callees_first(specs):
        if progress:
            progress(f"function {spec.name}")
        if spec.via:
            built[spec.name] = _calling_function(topology, spec, built, partition, blocks)
            continue
        outputs = spec.outputs
        if spec.name == "reactions":
            outputs = tuple((k, k) for k in REACTION_OUTPUTS if k in exprs)
        f = ca.Function(
            f"{topology.name}_{spec.name}",
            [inputs[i] for i in spec.inputs],
            [exprs[key] for _, key in outputs],
            list(spec.inputs),
            [name for name, _ in outputs],
        )
        built[spec.name] = split_function(f, split_above) if split_above else f
    out = {spec.name: built[spec.name] for spec in specs}
    return BuiltModel(out, report, partition, tuple(exprs["indeterminate"]), split_above)


def _callees_first(specs: list[FunctionSpec]) -> list[FunctionSpec]:
    """``specs`` ordered so that every function comes after the one it calls (``via``)."""
    done: set[str] = set()
    ordered: list[FunctionSpec] = []
    while len(ordered) < len(specs):
        ready = [s for s in specs if s not in ordered and (not s.via or s.via in done)]
        assert ready, "a cycle of via calls"
        ordered += ready
        done |= {s.name for s in ready}
    return ordered


REACTION_OUTPUTS = ("qdd", "F_grasp", "T_pseudo", "F_base", "F_contact", "F_contact_total")
"""The outputs of ``reactions``, where the model has them."""


def _calling_function(
    topology: Topology,
    spec: FunctionSpec,
    built: dict[str, ca.Function],
    partition: Partition | None,
    blocks: list[list[int]],
) -> ca.Function:
    """A function that calls ``spec.via`` (and small helpers) instead of copying it.

    ode: x = [q; qd] -> [position_rates(q, qd); fd(q, qd, u)]; ode_ind: qd = N qd_ind
    with N = velocity_map(q) (paper 001 (17)), then the same with qdd[ind] (42)-(43);
    fd_composite: (6) on each of the independent subtrees' DOF ``blocks``; reaction
    functions: the named outputs of ``reactions``.
    """
    callee, n_q = built[spec.via], len(topology.position_names)
    name = f"{topology.name}_{spec.name}"
    p = ca.MX.sym("p", len(topology.parameters))
    u = ca.MX.sym("u", len(topology.input_names))
    if spec.name in ("ode", "ode_ind"):
        n = n_q + (len(topology.state_dofs) if spec.name == "ode" else len(partition.independent))
        x = ca.MX.sym(spec.inputs[0], n)
        q, rates = x[:n_q], x[n_q:]
        qd = rates if spec.name == "ode" else built["velocity_map"](q, p) @ rates
        qdd = callee(q, qd, u, p)
        if spec.name == "ode_ind":
            qdd = ca.vertcat(*(qdd[k] for k in partition.independent))
        xdot = ca.vertcat(built["position_rates"](q, qd, p), qdd)
        return ca.Function(name, [x, u, p], [xdot], list(spec.inputs), list(spec.output_names))
    q = ca.MX.sym("q", n_q)
    qd = ca.MX.sym("qd", len(topology.state_dofs))
    if spec.name == "fd_composite":
        M = callee(q, p)
        rhs = built["joint_forces"](q, qd, u, p) - built["bias"](q, qd, p)
        qdd = ca.MX.zeros(qd.shape[0], 1)
        for dofs in blocks:  # (6) qdd = M^-1 (T - C), subtree by subtree
            qdd[dofs] = ca.solve(M[dofs, dofs], rhs[dofs], "ldl")
        return ca.Function(name, [q, qd, u, p], [qdd], list(spec.inputs), ["qdd"])
    values = callee.call({"q": q, "qd": qd, "tau": u, "p": p})
    if spec.name == "outputs":
        y = derived_outputs(topology, q, qd, p, values.get("F_contact"))
        return ca.Function(name, [q, qd, u, p], [y], list(spec.inputs), ["y"])
    return ca.Function(name, [q, qd, u, p], [values[key] for _, key in spec.outputs],
                       list(spec.inputs), list(spec.output_names))  # fmt: skip


def derived_outputs(
    topology: Topology, q: ca.MX, qd: ca.MX, p: ca.MX, F_contact: ca.MX | None
) -> ca.MX:
    """The topology's ``outputs`` expressions at (q, qd, p) and the contact forces."""
    env = {par.name: p[i] for i, par in enumerate(topology.parameters)}
    env |= {n: q[i] for i, n in enumerate(topology.position_names)}
    env |= {f"{n}_d": qd[i] for i, n in enumerate(topology.state_names)}
    for k, name in enumerate(topology.contact_force_names):  # 3 rows per wheel column
        assert F_contact is not None
        env[name] = F_contact[k % 3, k // 3]
    functions = CasadiSX().functions()  # CasADi's functions take MX as well
    return ca.vertcat(*(
        value.evaluate(env, functions, ca.MX) if isinstance(value, Expr) else ca.MX(value)
        for _, value in topology.outputs
    ))  # fmt: skip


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


def _reaction_forces(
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
    lam = ca.SX.sym("lam", loops.lam.shape[0]) if loops else None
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


def _independent_coordinates(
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
    N_dep = -alg.solve_regular(pick(alg, G, cols=dep), pick(alg, G, cols=ind)) if dep else None
    N = ca.SX.zeros(len(topology.state_dofs), len(ind))
    for i, k in enumerate(ind):
        N[k, i] = 1
    for i, k in enumerate(dep):
        N[k, :] = N_dep[i, :]  # (17) qd_dep = -E_dep^-1 E_ind qd_ind
    exprs["N"] = N
    return part


def _closed_chain_expressions(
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
    _reaction_forces(model, exprs, qdd, LoopData(lam, n_locks, index, report, G))
    exprs["closure_residual"] = closure.residual
    exprs["closure_G"] = pick(alg, closure.G, cols=topology.state_dofs)
    return report, assemble
