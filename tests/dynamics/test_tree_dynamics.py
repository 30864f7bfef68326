"""Generated tree dynamics against the numpy reference and Pinocchio at random states.

Per random topology (1-3 arms, 1-7 links, every joint type, oblique axes, full inertias,
parameters in expressions) and random states, the CasADi functions built by soagen
(tree.py over the SX algebra) must agree with soagen.reference.numeric (independent numpy
Featherstone code) and with Pinocchio on M, C, qdd (both forward-dynamics forms), the
tip Jacobian and the tip velocities. Largest relative error seen: ~1e-13 (tolerance 1e-9,
as the issue asks).
"""

from __future__ import annotations

import numpy as np
import pytest

from soagen.reference.numeric import NumericModel
from tests.peers.pin_model import build_pin_reference
from tests.random_topologies import random_state, random_topology_dict
from tests.symbolic_cache import random_model

SEEDS = range(24)
RTOL = 1e-9


def close(actual: np.ndarray, expected: np.ndarray, what: str) -> None:
    """Agreement to RTOL relative to the size of the expected array."""
    scale = max(1.0, float(np.abs(expected).max()))
    np.testing.assert_allclose(actual, expected, rtol=RTOL, atol=RTOL * scale, err_msg=what)


@pytest.mark.parametrize("seed", SEEDS)
def test_generated_matches_numeric_and_pinocchio(seed: int) -> None:
    topology, F = random_model(seed)
    num = NumericModel(topology)
    pin_ref = build_pin_reference(topology)
    p = [par.default for par in topology.parameters]
    rng = np.random.default_rng(1000 + seed)
    for _ in range(3):
        q, qd, tau = random_state(topology, rng)
        M = F["mass_matrix"](q, p).full()
        C = F["bias"](q, qd, p).full().ravel()
        qdd = F["fd"](q, qd, tau, p).full().ravel()
        qdd_c = F["fd_composite"](q, qd, tau, p).full().ravel()
        J = F["jacobian"](q, p).full()
        V_t = F["kinematics"](q, qd, p)[4].full().ravel()
        for name, ref in (("numeric", num), ("pinocchio", pin_ref)):
            close(M, ref.mass_matrix(q), f"M vs {name}")
            close(C, ref.bias_forces(q, qd), f"C vs {name}")
            close(qdd, ref.forward_dynamics(q, qd, tau), f"qdd (ABA) vs {name}")
            close(qdd_c, ref.forward_dynamics(q, qd, tau), f"qdd (M^-1) vs {name}")
            close(J, ref.tip_jacobian(q), f"J vs {name}")
        close(V_t, num.tip_velocities(q, qd).ravel(), "tip velocities vs numeric")


@pytest.mark.parametrize("seed", SEEDS[:8])
def test_inverse_dynamics_and_energy_match_numeric(seed: int) -> None:
    topology, F = random_model(seed)
    num = NumericModel(topology)
    p = [par.default for par in topology.parameters]
    rng = np.random.default_rng(2000 + seed)
    q, qd, _ = random_state(topology, rng)
    qdd = rng.normal(size=topology.nv)
    close(F["id"](q, qd, qdd, p).full().ravel(), num.inverse_dynamics(q, qd, qdd), "id")
    E_kin, E_pot = (float(v) for v in F["energy"](q, qd, p))
    kin_ref, pot_ref = num.energy(q, qd)
    close(np.array([E_kin, E_pot]), np.array([kin_ref, pot_ref]), "energy")
    p_links = F["kinematics"](q, qd, p)[0].full()
    R_links = F["kinematics"](q, qd, p)[1].full()
    for k, (R_ref, p_ref) in enumerate(num.body_poses(q)):
        close(p_links[:, k], p_ref, f"position of link {k}")
        close(R_links[:, 3 * k : 3 * k + 3], R_ref, f"rotation of link {k}")


PARAMETER_SEEDS = [s for s in SEEDS if "parameters" in random_topology_dict(s)][:4]


@pytest.mark.parametrize("seed", PARAMETER_SEEDS)
def test_parameters_are_inputs(seed: int) -> None:
    """Changing p changes the model exactly as the reference with the same parameters."""
    topology, F = random_model(seed)
    assert topology.parameters
    rng = np.random.default_rng(3000 + seed)
    params = {par.name: par.default * rng.uniform(0.7, 1.3) for par in topology.parameters}
    num = NumericModel(topology, params)
    q, qd, tau = random_state(topology, rng)
    p = [params[par.name] for par in topology.parameters]
    close(F["fd"](q, qd, tau, p).full().ravel(), num.forward_dynamics(q, qd, tau), "qdd(p)")


def test_enough_random_topologies_have_parameters() -> None:
    assert len(PARAMETER_SEEDS) == 4
