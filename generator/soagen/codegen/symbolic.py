"""The symbolic model of a topology: its symbols q, qd, qdd, tau, p and the tree's expressions.

One algebra back end (CasADi SX or SymPy) builds the tree operators at symbolic
coordinates (pseudo joints held at zero) and from them M, C, T, forward and inverse
dynamics, Jacobians, kinematics and energy (:mod:`soagen.dynamics.tree`), the
expressions every generated function is made of.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from soagen.dynamics import joint_forces as jf
from soagen.dynamics import kinematics as kin
from soagen.dynamics import tree as td
from soagen.dynamics.algebra import Algebra, Mat, Sym, pick
from soagen.dynamics.forces import element_joint_forces, element_potential
from soagen.dynamics.tire_law import SlipTire, slip_tires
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
    tree: kin.TreeOperators
    q_tree: Mat
    qd_tree: Mat
    qdd_tree: Mat
    exprs: dict[str, Mat] = field(default_factory=dict)
    lifts: dict[str, tuple[Sym, Sym]] = field(default_factory=dict)
    """Tire joint -> (h, h_dot), the terrain under its contact (joint_forces.terrain_lifts)."""
    tires: list[SlipTire] = field(default_factory=list)
    """The slip-tired contacts' laws at this state (empty without a slip law)."""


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
    tree = kin.tree_operators(alg, topology, q_t, qd_t, env, contacts)
    lifts = jf.terrain_lifts(alg, tree, env)
    tires = slip_tires(alg, topology, tree, q_t, qd_t, env, lifts) if topology.slip_arms else []
    return SymbolicModel(topology, alg, q, qd, qdd, tau, p, env, tree, q_t, qd_t, qdd_t,
                         lifts=lifts, tires=tires)  # fmt: skip


def position_rates(model: SymbolicModel) -> Mat:
    """q_dot = [qd; P_dot of each rolling contact (x, y)]: the kinematic ODE of q.

    A slip-tired contact's patch slides at v_slide besides rolling: its (x, y) move at
    P_dot + v_slide and its horizontal springs' coordinates (the deflection) at
    qd - A^T v_slide, so that G + d, the wheel's position, moves at the wheel's velocity.
    """
    if not model.tires:
        rates = [op.P_dot[0:2, :] for op in model.tree.links if op.P_dot is not None]
        return model.alg.vertcat([model.qd, *rates])
    alg, t = model.alg, model.topology
    row = {k: i for i, k in enumerate(t.state_dofs)}
    q_dot = [model.qd[i] for i in range(len(t.state_dofs))]
    slide = {tire.arm: tire for tire in model.tires}
    for arm in model.tree.arms:
        wheel = next((op for op in arm.links if op.P_dot is not None), None)
        if wheel is None:
            continue
        assert wheel.P_dot is not None
        rate = wheel.P_dot[0:2, :]
        if arm.arm.name in slide:
            tire = slide[arm.arm.name]
            rate = rate + tire.slide
            relax = tire.axes.T @ tire.slide  # A orthonormal: the slide along each spring
            for j, dof in enumerate(tire.dofs):
                q_dot[row[dof]] = q_dot[row[dof]] - relax[j]
        q_dot += [rate[0], rate[1]]
    return alg.matrix([[v] for v in q_dot])


def tire_slip_expressions(model: SymbolicModel) -> dict[str, Mat]:
    """The ``tire_slip`` outputs: one column per slip-tired contact (arm order)."""
    alg, tires = model.alg, model.tires
    return {
        "F_tire": alg.horzcat([tire.F for tire in tires]),
        "slip": alg.horzcat([tire.slip for tire in tires]),
        "v_slide": alg.horzcat([tire.slide for tire in tires]),
        "P_slide": alg.matrix([[tire.P_slide for tire in tires]]),
        "P_deflection": alg.matrix([[tire.P_deflection for tire in tires]]),
    }


def applied_forces(model: SymbolicModel) -> Mat:
    """T (tree coordinates): joint inputs, springs and dampers, and force elements."""
    alg, t = model.alg, model.topology
    slip = {dof: tire.T[j] for tire in model.tires for j, dof in enumerate(tire.dofs)}
    T = jf.joint_forces(alg, t, model.q_tree, model.qd_tree, model.tau, model.env, model.lifts,
                        slip)  # fmt: skip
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
