"""Stage 5: the model's named CasADi Functions (state space and outputs).

Every function takes named inputs ``q`` (joint positions), ``qd`` (joint velocities),
``tau`` (actuator inputs, in the order of the actuated DOF) and ``p`` (parameters, in the
order of the topology's ``parameters``), and returns named outputs, so that MPC code can
use them without soagen. The state is x = [q; qd], the input u = tau. q holds the joint
positions and, for rolling bases, the contact points' ground coordinates, which have no
velocity of their own: q_dot = [qd; N_c(q) qd].
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from soagen.codegen.reactions import (
    closed_chain_expressions,
    independent_coordinates,
    reaction_forces,
)
from soagen.codegen.specs import FUNCTION_SPECS, REACTION_OUTPUTS, FunctionSpec
from soagen.codegen.split import split_function
from soagen.codegen.symbolic import (
    Progress,
    position_rates,
    symbolic_model,
    tire_slip_expressions,
    tree_expressions,
)
from soagen.dynamics import tree as td
from soagen.dynamics.algebra import CasadiSX
from soagen.dynamics.analysis import (
    Partition,
    RankReport,
    check_mass_matrix,
)
from soagen.model.expressions import Expr
from soagen.model.topology import Topology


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
    if model.tires:
        exprs.update(tire_slip_expressions(model))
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
        report, assemble = closed_chain_expressions(model, exprs, progress)
        partition = independent_coordinates(model, exprs, report, assemble)
    else:
        reaction_forces(model, exprs, exprs["qdd_tree"])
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
    independent = partition.independent if partition is not None else ()
    if spec.name in ("ode", "ode_ind"):
        n = n_q + (len(topology.state_dofs) if spec.name == "ode" else len(independent))
        x = ca.MX.sym(spec.inputs[0], n)
        q, rates = x[:n_q], x[n_q:]
        qd = rates if spec.name == "ode" else built["velocity_map"](q, p) @ rates
        qdd = callee(q, qd, u, p)
        if spec.name == "ode_ind":
            qdd = ca.vertcat(*(qdd[k] for k in independent))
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
