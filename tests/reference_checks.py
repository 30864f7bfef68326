"""The reference checks as functions of a built model: each returns its worst error.

Used by the tests of the generated models and by tests/test_check_mutations.py, which
breaks models on purpose and requires every check to see it. All errors are NaN-safe
(tests/checks.py): a non-finite value anywhere is ``inf``.

* :func:`kane_cart_error`: the two-wheeled cart against the SymPy Kane model;
* :func:`kkt_error` / :func:`pinocchio_error`: closed-chain qdd against the numpy KKT
  solution (soagen.reference.numeric_closure) and against Pinocchio's ``constraintDynamics``;
* :func:`energy_error`: an undamped, unforced motion of the generated ``ode`` (DOP853)
  keeps the reference's energy (soagen.reference.numeric / numeric_closure, not the model's own
  energy function, so a consistently wrong model is seen too).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from soagen.codegen.build import BuiltModel
from soagen.model.topology import Topology
from soagen.reference.numeric import NumericModel
from soagen.reference.numeric_closure import ClosedChainNumeric
from tests.checks import energy_drift, rel_err, worst, worst_rel
from tests.peers import kane_cart

State = tuple[np.ndarray, np.ndarray, np.ndarray]


def defaults(topology: Topology) -> list[float]:
    """The parameter vector ``p`` at the topology's defaults."""
    return [par.default for par in topology.parameters]


def consistent_states(topology: Topology, seed: int, n: int = 4) -> Iterator[State]:
    """Random (q, qd, tau) on the constraint manifold, by the numeric reference."""
    ref = ClosedChainNumeric(topology)
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q, qd = ref.project_consistent(0.1 * rng.normal(size=ref.nq), rng.normal(size=ref.nv))
        yield q, qd, rng.normal(size=len(topology.input_names))


def kkt_error(topology: Topology, built: BuiltModel, seed: int = 0, n: int = 4) -> float:
    """Worst relative difference of the generated qdd and closure from the KKT reference.

    At the reference's consistent states: qdd against its KKT solve, and the generated
    ``closure`` residual against the reference's (zero there; a wrong grasp frame shows
    only at the position level when the load carries no mass).
    """
    F, p, ref = built.functions, defaults(topology), ClosedChainNumeric(topology)
    errors = []
    for q, qd, tau in consistent_states(topology, seed, n):
        qdd = F["fd"](q, qd, tau, p).full().ravel()
        errors.append(rel_err(qdd, ref.forward_dynamics(q, qd, tau)[0]))
        errors.append(rel_err(F["closure"](q, p)[0].full().ravel(), ref.closure_residual(q)))
    return worst(errors)


def pinocchio_error(topology: Topology, built: BuiltModel, seed: int = 0, n: int = 4) -> float:
    """Worst relative difference of the generated qdd from Pinocchio's loop dynamics."""
    from tests.peers.pin_model import build_pin_closed_chain

    F, p, pin_ref = built.functions, defaults(topology), build_pin_closed_chain(topology)
    errors = []
    for q, qd, tau in consistent_states(topology, seed, n):
        qdd_pin, _ = pin_ref.forward_dynamics(q, qd, tau, mu=1e-2, max_iter=200)
        errors.append(rel_err(F["fd"](q, qd, tau, p).full().ravel(), qdd_pin))
    return worst(errors)


MAX_ODE_CALLS = 100_000
"""More right-hand-side calls than this for one motion counts as a failed integration."""


class _Diverged(Exception):
    """The generated ode returned a non-finite xdot, or the integration did not end."""


def energy_error(
    topology: Topology, built: BuiltModel, duration: float = 0.5, seed: int = 7
) -> float:
    """Relative drift of the reference's energy along the generated ``ode`` (u = 0).

    From a random consistent state, DOP853 at rtol = atol = 1e-11; the drift is
    ``max |E - E_0| / (|E_0| + max kinetic)`` with E from soagen.reference.numeric_closure (closed
    chains) or soagen.reference.numeric (trees). Only for models without damping or inputs doing
    work (u = 0).
    """
    F, p = built.functions, defaults(topology)
    n = len(topology.state_dofs)
    if topology.loads:
        ref: NumericModel | ClosedChainNumeric = ClosedChainNumeric(topology)
        q0, qd0, _ = next(consistent_states(topology, seed, 1))
    else:
        ref = NumericModel(topology)
        rng = np.random.default_rng(seed)
        q0, qd0 = rng.uniform(-1.0, 1.0, n), rng.normal(size=n)
    nq = len(q0)
    u = np.zeros(len(topology.input_names))
    calls = [0]

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        xdot = F["ode"](x, u, p).full().ravel()
        calls[0] += 1
        if not np.isfinite(xdot).all() or calls[0] > MAX_ODE_CALLS:
            raise _Diverged  # solve_ivp would shrink its step for ever on NaN
        return xdot

    try:
        sol = solve_ivp(
            rhs,
            (0.0, duration),
            np.concatenate([q0, qd0]),
            method="DOP853",
            rtol=1e-11,
            atol=1e-11,
            t_eval=np.linspace(0.0, duration, 11),
        )
    except _Diverged:
        return float("inf")
    if not sol.success or sol.y.shape[1] != 11:
        return float("inf")
    energies = [ref.energy(x[:nq], x[nq:]) for x in sol.y.T]
    return energy_drift([k + v for k, v in energies], [k for k, _ in energies])


def kane_cart_error(
    functions: Mapping[str, ca.Function], h: float, seed: int, n: int = 20
) -> float:
    """The cart's accelerations, contact forces and rates against Kane at random states.

    Also requires the individual lateral forces to be NaN (a self-stress leaves them
    indeterminate) and every other output finite: otherwise ``inf``.
    """
    F, rng = functions, np.random.default_rng(seed)
    errors: list[float] = []
    for _ in range(n):
        values = rng.uniform(-1.5, 1.5, len(kane_cart.STATE_NAMES))
        s = dict(zip(kane_cart.STATE_NAMES, values.tolist(), strict=True))
        tau = rng.uniform(-2, 2, 2)
        ref = kane_cart.forward(h, s, tuple(tau))
        q, qd = kane_cart.model_coordinates(s)
        qdd = F["fd"](q, qd, tau, [h]).full().ravel()
        per_wheel, total = (v.full() for v in F["contact_forces"](q, qd, tau, [h]))
        xdot = F["ode"](np.r_[q, qd], tau, [h]).full().ravel()
        lateral = np.array([-np.sin(s["psi"]), np.cos(s["psi"]), 0.0])
        pairs = [
            (qdd[2] - qdd[3], ref["theta_dd"]),
            (qdd[6] - qdd[7], ref["theta_dd"]),
            (qdd[2], ref["phi1_dd"]),
            (qdd[6], ref["phi2_dd"]),
            (qdd[0], ref["psi_dd"]),
            (qdd[4], ref["psi_dd"]),
            (abs(qdd[1]) + abs(qdd[5]), 0.0),  # camber stays zero on flat ground
            (per_wheel[2, 0], ref["N1"]),
            (per_wheel[2, 1], ref["N2"]),
            (per_wheel[0, 0], ref["F1"]),
            (per_wheel[0, 1], ref["F2"]),
            (float(lateral @ total.ravel()), ref["L_sum"]),
            ((xdot[8] + xdot[10]) / 2, ref["x_d"]),  # axle midpoint = mean of contacts
            ((xdot[9] + xdot[11]) / 2, ref["y_d"]),
        ]
        if not np.isnan(per_wheel[1]).all():  # the individual lateral forces: self-stress
            return float("inf")
        errors.append(worst_rel(pairs))
        errors.append(rel_err(xdot, np.r_[xdot[:12], qdd]))  # ode's qdd is fd's
    return worst(errors)
