"""The table of generated functions: named inputs and outputs, doc, which models have each.

:data:`FUNCTION_SPECS` lists them in emission order (the order of the C file);
``via`` names the function a calling function evaluates instead of holding its own copy
of the dynamics, so the generated C holds each expression graph once.
"""

from __future__ import annotations

from dataclasses import dataclass

from soagen.model.topology import Topology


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
            "no_slip": not topology.slip_arms,
            "slip": bool(topology.slip_arms),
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
        models="no_slip",
        via="fd",
    ),
    FunctionSpec(
        "ode",
        ("x", "u", "p"),
        (("xdot", "xdot"),),
        "state derivative [q_dot; qdd] of x = [q; qd] under inputs u = tau (q_dot = qd less "
        "the slip tires' patch sliding on their horizontal springs, then the rolling contact "
        "points' ground velocities, sliding included); calls position_rates and fd",
        models="slip",
        via="fd",
    ),
    FunctionSpec(
        "position_rates",
        ("q", "qd", "p"),
        (("q_dot", "q_dot"),),
        "q_dot = [qd; ground velocity (x, y) of each rolling contact point]",
        models="no_slip",
    ),
    FunctionSpec(
        "position_rates",
        ("q", "qd", "p"),
        (("q_dot", "q_dot"),),
        "q_dot = [qd - A^T v_slide on a slip tire's horizontal springs; ground velocity "
        "(x, y) of each rolling contact point, rolling plus the patch's sliding v_slide]",
        models="slip",
    ),
    FunctionSpec(
        "tire_slip",
        ("q", "qd", "p"),
        _same("F_tire", "slip", "v_slide", "P_slide", "P_deflection"),
        "the slip tires (one column per slip-tired contact, arm order): F_tire the ground's "
        "horizontal force on the wheel [longitudinal; lateral] in its heading frame (N); "
        "slip the transient slips [kappa'; alpha'] = d / sigma; v_slide the contact patch's "
        "sliding velocity on the ground (world x, y, m/s); P_slide the friction work rate "
        "(W, >= 0); P_deflection the power into the tire deflection (W); d/dt of the "
        "mechanical energy gets -(P_slide + P_deflection) from each tire",
        models="slip",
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


REACTION_OUTPUTS = ("qdd", "F_grasp", "T_pseudo", "F_base", "F_contact", "F_contact_total")
"""The outputs of ``reactions``, where the model has them."""
