"""Physics of the generated tree models, checked without any reference implementation.

- Undamped, unactuated motion conserves total energy: random topologies integrated with
  DOP853 at rtol = atol = 1e-12 for 1 s keep |E - E0| / (|E0| + E_kin,max) below 1e-9
  (seen: at most 3.4e-12 over these seeds, with joints moving up to 10 rad).
- With damping and inputs, dE/dt (CasADi gradient of the energy function, times the
  generated xdot) equals the input power qd . (S_u tau) minus the damper dissipation, to
  1e-10 relative.
- Static equilibrium: at rest, C(q, 0) minus the spring forces is the gradient of the
  gravitational potential, to 1e-10.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp

from soagen.codegen.build import casadi_functions
from soagen.model.parse import parse_topology
from tests.checks import energy_drift
from tests.random_topologies import random_state, random_topology_dict
from tests.symbolic_cache import random_model


def undamped(seed: int):  # type: ignore[no-untyped-def]
    """Random topology ``seed`` with every damper removed."""
    data = random_topology_dict(seed, max_arms=2, max_links=5)
    for arm in data["arms"]:
        for link in arm["links"]:
            link["joint"].pop("damping", None)
    topology = parse_topology(yaml.safe_dump(data), f"undamped_{seed}.yaml")
    return topology, casadi_functions(topology)


def total_energy(F, q, qd, p) -> float:  # type: ignore[no-untyped-def]
    kin, pot = F["energy"](q, qd, p)
    return float(kin) + float(pot)


@pytest.mark.parametrize("seed", range(4))
def test_energy_is_conserved_without_damping_and_input(seed: int) -> None:
    topology, F = undamped(seed)
    p = [par.default for par in topology.parameters]
    rng = np.random.default_rng(seed)
    q0, qd0, _ = random_state(topology, rng)
    u = np.zeros(len(topology.actuated_dofs))
    ode = F["ode"]
    n = topology.nv

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        return ode(x, u, p).full().ravel()

    sol = solve_ivp(
        rhs,
        (0.0, 1.0),
        np.concatenate([q0, 0.5 * qd0]),
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        dense_output=False,
        t_eval=np.linspace(0, 1, 21),
    )
    assert sol.success
    energies = [total_energy(F, x[:n], x[n:], p) for x in sol.y.T]
    kin = [float(F["energy"](x[:n], x[n:], p)[0]) for x in sol.y.T]
    drift = energy_drift(energies, kin)
    assert drift < 1e-9, f"relative energy drift {drift:.2e}"


@pytest.mark.parametrize("seed", range(6))
def test_energy_rate_equals_input_power_minus_dissipation(seed: int) -> None:
    topology, F = random_model(seed)
    n, p = topology.nv, [par.default for par in topology.parameters]
    x, u = ca.SX.sym("x", 2 * n), ca.SX.sym("u", len(topology.actuated_dofs))
    kin, pot = F["energy"](x[:n], x[n:], p)
    E_dot = ca.jacobian(kin + pot, x) @ F["ode"](x, u, p)
    rate = ca.Function("rate", [x, u], [E_dot])
    damping = np.array([float(v) for j in topology.joints for v in j.damping])
    rng = np.random.default_rng(seed)
    for _ in range(3):
        q, qd, tau = random_state(topology, rng)
        S_u_tau = np.zeros(n)
        S_u_tau[list(topology.actuated_dofs)] = tau
        power = qd @ S_u_tau - qd @ (damping * qd)
        measured = float(rate(np.concatenate([q, qd]), tau))
        scale = abs(qd) @ (abs(S_u_tau) + damping * abs(qd)) + 1.0
        assert abs(measured - power) < 1e-10 * scale


@pytest.mark.parametrize("seed", range(6))
def test_static_gravity_forces_are_the_potential_gradient(seed: int) -> None:
    topology, F = random_model(seed)
    n, p = topology.nv, [par.default for par in topology.parameters]
    q = ca.SX.sym("q", n)
    grad = ca.Function("g", [q], [ca.jacobian(F["energy"](q, ca.DM.zeros(n), p)[1], q).T])
    rng = np.random.default_rng(seed)
    q0, _, _ = random_state(topology, rng)
    zero, no_input = np.zeros(n), np.zeros(len(topology.actuated_dofs))
    generalized_gravity = F["bias"](q0, zero, p) - F["joint_forces"](q0, zero, no_input, p)
    np.testing.assert_allclose(
        generalized_gravity.full().ravel(), grad(q0).full().ravel(), rtol=1e-10, atol=1e-10
    )
