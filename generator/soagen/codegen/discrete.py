"""Discrete-time stage functions for MPC: a fixed RK4 step of the model and its sensitivities.

From a built model's state-space function (``ode_ind`` for closed chains, state x_ind =
[q; qd_ind]; ``ode`` for trees, x = [q; qd]) and a step h (s), the per-stage functions a
multiple-shooting MPC needs, each a ``casadi.Function`` with named inputs and outputs
(``.casadi`` file and C, as the model's other functions):

- ``ode_jac(x, u, p) -> (xdot, A_c, B_c)``: the continuous dynamics and their Jacobians
  A_c = d xdot / dx (1/s), B_c = d xdot / du, by algorithmic differentiation of the
  expanded SX graph (no finite differences): one compiled reverse sweep of the
  accelerations called once per acceleration row, after a head that computes xdot, the
  position rates' Jacobian and the values the sweeps read (:func:`ode_jacobian`). The
  large function; cut into pieces for gcc when asked.
- ``step(x, u, p) -> x_next``: one explicit RK4 step of h with u held, four calls of the
  state-space function (whose C the model already holds).
- ``step_jac(x, u, p) -> (x_next, A, B)``: the same step and its exact Jacobians A = dx+/dx,
  B = dx+/du by the chain rule over the four stages, four calls of ``ode_jac``::

      X_1 = x,            D_1 = [I 0]            (D_i = dX_i / d[x; u])
      k_i = f(X_i, u),    K_i = A_c(X_i) D_i + [0 B_c(X_i)]
      X_i+1 = x + c_i h k_i,  D_i+1 = [I 0] + c_i h K_i,   c = (1/2, 1/2, 1)
      x+ = x + h/6 (k_1 + 2 k_2 + 2 k_3 + k_4),  [A B] = [I 0] + h/6 (K_1 + 2 K_2 + 2 K_3 + K_4)

  so the C holds the Jacobian once (not four inlined copies: the expanded RK4 step's own
  SX Jacobian is ten times larger) and four dense (n x n)(n x n+m) products.
- ``outputs_jac(x, u, p) -> (y, C, D)``: the topology's derived outputs (e.g. the
  vehicle's LTR) at the stage's state and their Jacobians C = dy/dx, D = dy/du, for
  constraints; only for models with ``outputs``.

Every function is per stage: a horizon is the caller's loop (or ``map``), never unrolled.

An implicit step is not built: the systems here are not stiff at the MPC steps used
(docs/mpc.md); a stiff model (the vehicle's tires and suspension) would want an implicit
Runge-Kutta (collocation) step, its Newton iterations inside the stage and the
sensitivities by the implicit function theorem.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca

from soagen.codegen.build import BuiltModel
from soagen.codegen.specs import FunctionSpec
from soagen.codegen.split import MAX_PIECE_INSTRUCTIONS, separate_input, split_function
from soagen.codegen.symbolic import Progress
from soagen.model.topology import Topology

RK4_NODES = (0.5, 0.5, 1.0)
"""Where the RK4 stages 2-4 evaluate the dynamics, as fractions of h."""
RK4_WEIGHTS = (1.0, 2.0, 2.0, 1.0)
"""Weights of the four stages, to be divided by 6."""


def state_function(built: BuiltModel) -> ca.Function:
    """The state-space function the stages step: ``ode_ind`` (closed chains) or ``ode``."""
    return built.functions["ode_ind"] if "ode_ind" in built.functions else built.functions["ode"]


def _symbols(f: ca.Function, sym: Callable[..., ca.SX | ca.MX]) -> list[ca.SX | ca.MX]:
    """Symbols for the inputs of the state-space function ``f`` (x or x_ind, u, p)."""
    return [sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]


def _smaller_jacobian(f: ca.SX, x: ca.SX, u: ca.SX, p: ca.SX) -> ca.SX:
    """The Jacobian d f / d[x; u] (dense): CasADi's choice of sweeps or all reverse, the shorter.

    For a closed chain the accelerations (few rows, each a function of every state) are
    cheaper by reverse sweeps than CasADi's heuristic makes them (the cart: 67 000
    operations against 80 000).
    """
    z = ca.vertcat(x, u)
    candidates = [ca.jacobian(f, z)]
    reverse = ca.Function("f", [x, u, p], [f], {"ad_weight": 1, "ad_weight_sp": 1})
    jx, ju = reverse.jacobian()(x, u, p, f)[:2]
    candidates.append(ca.horzcat(jx, ju))
    sizes = [ca.Function("J", [x, u, p], [J]).n_instructions() for J in candidates]
    return ca.densify(candidates[sizes.index(min(sizes))])


HEAVY_ROW_FRACTION = 0.75
"""A row of xdot whose own graph has at least this fraction of the largest row's operations
is differentiated by a reverse sweep of its own (the accelerations); the others inline."""


def heavy_rows(xdot: ca.SX, inputs: list[ca.SX]) -> list[int]:
    """The rows of ``xdot`` that depend on (nearly) the whole graph: the accelerations.

    A row's cost is the number of operations of the function computing that row alone.
    """
    cost = [ca.Function("row", inputs, [xdot[r]]).n_instructions() for r in range(xdot.shape[0])]
    return [r for r, c in enumerate(cost) if c >= HEAVY_ROW_FRACTION * max(cost)]


def ode_jacobian(ode: ca.Function, name: str) -> ca.Function:
    """``name(x, u, p) -> (xdot, A_c, B_c)``: the continuous dynamics and their Jacobians.

    ``ode`` is expanded to one SX graph (common subexpressions merged). A_c = d xdot / dx
    and B_c = d xdot / du (dense) by reverse-mode AD in two compiled parts, so that the C
    holds each operation once while the call repeats only the sweeps:

    - ``name_head(x, u, p) -> tape``: xdot, the Jacobian of the light rows (the position
      rates: small graphs, by :func:`_smaller_jacobian`) and every value the sweeps read;
    - ``name_tail(x, u, p, seed, tape) -> (xdot, J_light, seed^T d xdot_heavy / d[x; u])``:
      one reverse sweep over the heavy rows (:func:`heavy_rows`), called once per heavy
      row with a unit seed (the rows of the Jacobian).

    The same arithmetic as CasADi's reverse sweeps of the whole graph (which also share
    the forward values), in about half the C for the cart. Head and tail are not cut into
    pieces: a cut piece of the head, reading and writing some 1 600 values behind CasADi's
    null tests, took gcc over 75 s at -O1 against 6-10 s for its neighbours, while the
    uncut head and tail of the cart compile in 15 s (docs/mpc.md).
    """
    sx = ode.expand() if not ode.is_a("SXFunction") else ode
    x, u, p = _symbols(ode, ca.SX.sym)
    xdot = sx(x, u, p)
    heavy = heavy_rows(xdot, [x, u, p])
    light = [r for r in range(xdot.shape[0]) if r not in heavy]
    seed = ca.SX.sym("seed", len(heavy))
    J_light = _smaller_jacobian(xdot[light], x, u, p) if light else ca.SX(0, 0)
    sweep = ca.jtimes(xdot[heavy], ca.vertcat(x, u), seed, True)  # seed^T d xdot_heavy / dz
    names = [ode.name_in(0), ode.name_in(1), ode.name_in(2), "seed"]
    whole = ca.Function(name, [x, u, p, seed], [xdot, J_light, sweep], names,
                        ["xdot", "J_light", "sweep"], {"cse": True})  # fmt: skip
    head, tail = separate_input(whole, 3)
    xm, um, pm = _symbols(ode, ca.MX.sym)
    tape = head(xm, um, pm, ca.DM.zeros(len(heavy)))
    rows: list[ca.MX] = [ca.MX()] * xdot.shape[0]
    xdot_m, J_light_m = ca.MX(), ca.MX()
    for i, r in enumerate(heavy):
        xdot_m, J_light_m, row = tail(xm, um, pm, ca.DM.eye(len(heavy))[:, i], tape)
        rows[r] = row.T
    for i, r in enumerate(light):
        rows[r] = J_light_m[i, :]
    J = ca.vertcat(*rows)
    nx = x.shape[0]
    return ca.Function(
        name,
        [xm, um, pm],
        [xdot_m, J[:, :nx], J[:, nx:]],
        [ode.name_in(0), ode.name_in(1), ode.name_in(2)],
        ["xdot", "A_c", "B_c"],
    )


def rk4_step(ode: ca.Function, h: float, name: str) -> ca.Function:
    """``name(x, u, p) -> x_next``: one explicit RK4 step of ``h`` (s) of ``ode``, u held."""
    if not h > 0:
        raise ValueError(f"the step must be positive, not {h} s")
    x, u, p = _symbols(ode, ca.MX.sym)
    k = [ode(x, u, p)]
    for c in RK4_NODES:
        k.append(ode(x + c * h * k[-1], u, p))
    x_next = x + h / 6 * sum((w * ki for w, ki in zip(RK4_WEIGHTS, k, strict=True)), ca.MX(0))
    return ca.Function(name, [x, u, p], [x_next], [ode.name_in(i) for i in range(3)], ["x_next"])


def rk4_step_jacobian(ode_jac: ca.Function, h: float, name: str) -> ca.Function:
    """``name(x, u, p) -> (x_next, A, B)``: the RK4 step and its Jacobians (chain rule).

    ``ode_jac`` is :func:`ode_jacobian`'s function; it is called once per stage (module
    doc). A = dx+/dx, B = dx+/du, dense.
    """
    if not h > 0:
        raise ValueError(f"the step must be positive, not {h} s")
    x, u, p = _symbols(ode_jac, ca.MX.sym)
    nx, nu = x.shape[0], u.shape[0]
    E = ca.horzcat(ca.DM.eye(nx), ca.DM.zeros(nx, nu))  # d x / d[x; u]
    U = ca.horzcat(ca.DM.zeros(nu, nx), ca.DM.eye(nu))  # d u / d[x; u]
    X, D = x, E
    k_sum, K_sum = ca.MX.zeros(nx, 1), ca.MX.zeros(nx, nx + nu)
    for i, w in enumerate(RK4_WEIGHTS):
        f, A_c, B_c = ode_jac(X, u, p)
        K = ca.mtimes(ca.horzcat(A_c, B_c), ca.vertcat(D, U))
        k_sum += w * f
        K_sum += w * K
        if i < len(RK4_NODES):
            c = RK4_NODES[i] * h
            X, D = x + c * f, E + c * K
    x_next = x + h / 6 * k_sum
    AB = E + h / 6 * K_sum
    return ca.Function(
        name,
        [x, u, p],
        [x_next, AB[:, :nx], AB[:, nx:]],
        [ode_jac.name_in(i) for i in range(3)],
        ["x_next", "A", "B"],
    )


def stage_outputs(
    built: BuiltModel, topology: Topology, name: str, split_above: int = 0
) -> ca.Function:
    """``name(x, u, p) -> (y, C, D)``: derived outputs at a stage state and their Jacobians.

    The state is that of :func:`state_function` (x = [q; qd], or x_ind = [q; qd_ind] with
    qd = N(q) qd_ind by ``velocity_map``); y = ``outputs(q, qd, u, p)``, C = dy/dx, D =
    dy/du from the expanded SX graph (dense).
    """
    ode = state_function(built)
    n_q = len(topology.position_names)
    x, u, p = _symbols(ode, ca.MX.sym)
    q, rates = x[:n_q], x[n_q:]
    qd = built.functions["velocity_map"](q, p) @ rates if "ode_ind" in built.functions else rates
    y_mx = built.functions["outputs"](q, qd, u, p)
    expanded = ca.Function("y", [x, u, p], [y_mx]).expand()
    xs, us, ps = _symbols(ode, ca.SX.sym)
    y = expanded(xs, us, ps)
    f = ca.Function(
        name,
        [xs, us, ps],
        [y, ca.densify(ca.jacobian(y, xs)), ca.densify(ca.jacobian(y, us))],
        [ode.name_in(i) for i in range(3)],
        ["y", "C", "D"],
    )
    return split_function(f, split_above) if split_above else f


def discrete_specs(built: BuiltModel, topology: Topology, h: float) -> tuple[FunctionSpec, ...]:
    """The model.json entries (name, inputs, outputs, doc) of :func:`mpc_functions`."""
    source = "ode_ind" if "ode_ind" in built.functions else "ode"
    state = "x_ind = [q; qd_ind]" if source == "ode_ind" else "x = [q; qd]"
    ins = tuple(state_function(built).name_in())
    specs = [
        FunctionSpec(
            "ode_jac",
            ins,
            (("xdot", "xdot"), ("A_c", "A_c"), ("B_c", "B_c")),
            f"{source} and its Jacobians A_c = d xdot/d{ins[0]} (1/s), B_c = d xdot/du, by "
            "algorithmic differentiation of the expanded SX graph (dense); the stage "
            "sensitivities of step_jac call it",
        ),
        FunctionSpec(
            "step",
            ins,
            (("x_next", "x_next"),),
            f"MPC stage: {state} after one explicit RK4 step of h = {h:g} s of {source}, "
            "u held over the step; calls it four times",
            via=source,
        ),
        FunctionSpec(
            "step_jac",
            ins,
            (("x_next", "x_next"), ("A", "A"), ("B", "B")),
            f"the RK4 step of h = {h:g} s (as step) and its exact Jacobians A = "
            f"dx_next/d{ins[0]}, B = dx_next/du (dense), by the chain rule over the four "
            "stages: four calls of ode_jac",
            via="ode_jac",
        ),
    ]
    if "outputs" in built.functions:
        specs.append(
            FunctionSpec(
                "outputs_jac",
                ins,
                (("y", "y"), ("C", "C"), ("D", "D")),
                f"the derived outputs (names.outputs) at the stage state {state} and input "
                f"u, with their Jacobians C = dy/d{ins[0]}, D = dy/du (dense), for "
                "constraints",
                models="outputs",
            )
        )
    return tuple(specs)


def mpc_functions(
    built: BuiltModel,
    topology: Topology,
    h: float,
    split_above: int = 0,
    progress: Progress | None = None,
) -> dict[str, ca.Function]:
    """The stage functions of the module doc for a step of ``h`` (s), by short name.

    C names are ``<model>_<short name>``; ``split_above`` > 0 cuts ``outputs_jac`` into
    pieces of at most that many operations (faster gcc, slightly slower calls);
    ``ode_jac``'s head and tail are never cut (:func:`ode_jacobian`).
    """
    if not h > 0:
        raise ValueError(f"the MPC step must be positive, not {h} s")
    say = progress or (lambda _msg: None)
    ode = state_function(built)
    name = topology.name
    say("function ode_jac (Jacobian of the state-space function)")
    out = {"ode_jac": ode_jacobian(ode, f"{name}_ode_jac")}
    say(f"functions step, step_jac (RK4, h = {h:g} s)")
    out["step"] = rk4_step(ode, h, f"{name}_step")
    out["step_jac"] = rk4_step_jacobian(out["ode_jac"], h, f"{name}_step_jac")
    if "outputs" in built.functions:
        say("function outputs_jac")
        out["outputs_jac"] = stage_outputs(built, topology, f"{name}_outputs_jac", split_above)
    return out


@dataclass(frozen=True)
class MpcStages:
    """What a model folder records of its MPC stage functions (model.json ``mpc``)."""

    step: float
    """The step h of ``step`` and ``step_jac`` (s)."""
    source: str
    """The state-space function they step: ``ode_ind`` or ``ode``."""
    specs: tuple[FunctionSpec, ...]
    split_above: int = 0
    """The piece size ``outputs_jac`` is cut into (0: not cut); ``ode_jac`` is never cut."""

    def description(self) -> dict[str, Any]:
        """model.json's ``mpc`` entry: step, method, state, the functions' names."""
        return {
            "step": self.step,
            "method": "rk4",
            "source": self.source,
            "state": "x_ind" if self.source == "ode_ind" else "x",
            "functions": [spec.name for spec in self.specs],
            "split_above": self.split_above or None,
        }


def add_mpc_functions(
    built: BuiltModel, topology: Topology, h: float, progress: Progress | None = None
) -> MpcStages:
    """Add :func:`mpc_functions` of step ``h`` (s) to ``built.functions``; describe them.

    They are then written with the model's other functions (``.casadi``, C, model.json,
    :func:`soagen.codegen.emit.write_model_files` with the returned description).
    ``outputs_jac`` is cut into C pieces of ``built.split_above`` operations, or of
    :data:`soagen.codegen.split.MAX_PIECE_INSTRUCTIONS` if the model's functions are not
    cut; ``ode_jac`` is a head and a sweep function, uncut (the cart's ``step_jac`` and
    callees: 15 s of gcc CPU at -O1, 29 s at -O2, on a loaded machine; docs/mpc.md).
    """
    split = built.split_above or MAX_PIECE_INSTRUCTIONS
    functions = mpc_functions(built, topology, h, split, progress)
    stages = MpcStages(h, "ode_ind" if "ode_ind" in built.functions else "ode",
                       discrete_specs(built, topology, h), split)  # fmt: skip
    built.functions.update(functions)
    return stages
