"""Arms whose bases sit on links of other arms: one tree, checked against references.

The generated torso-with-two-arms model (examples/torso_two_arms.yaml) and random
branching trees against soagen.reference.numeric (Featherstone over parent indices) and Pinocchio
at random states: M, C, qdd (both forms), tip Jacobians, energy, to 1e-9 relative.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from soagen.codegen.build import casadi_functions
from soagen.model.parse import load_topology, parse_topology
from soagen.reference.numeric import NumericModel
from tests.conftest import EXAMPLES
from tests.peers.pin_model import build_pin_reference
from tests.random_topologies import random_state, random_topology_dict


def close(actual: np.ndarray, expected: np.ndarray, what: str) -> None:
    scale = max(1.0, float(np.abs(expected).max()))
    np.testing.assert_allclose(actual, expected, rtol=1e-9, atol=1e-9 * scale, err_msg=what)


def branching(seed: int) -> str:
    """A random topology whose later arms sit on random links of earlier arms."""
    data = random_topology_dict(seed, max_arms=3, max_links=4)
    rng = np.random.default_rng(seed)
    for a, arm in enumerate(data["arms"][1:], start=1):
        links = [lk["name"] for other in data["arms"][:a] for lk in other["links"]]
        arm.setdefault("base", {})["body"] = str(rng.choice(links))
    return yaml.safe_dump(data, sort_keys=False)


SEEDS = [s for s in range(40) if len(random_topology_dict(s, 3, 4)["arms"]) > 1][:8]


@pytest.mark.parametrize("source", ["example", *SEEDS])
def test_branching_tree_matches_numeric_reference(source: object) -> None:
    if source == "example":
        topology = load_topology(EXAMPLES / "torso_two_arms.yaml")
    else:
        topology = parse_topology(branching(int(source)), f"branching_{source}.yaml")  # type: ignore[call-overload]
    assert any(arm.base_body for arm in topology.arms)
    F, num, pin_ref = (
        casadi_functions(topology),
        NumericModel(topology),
        build_pin_reference(topology),
    )
    p = [par.default for par in topology.parameters]
    rng = np.random.default_rng(7)
    for _ in range(3):
        q, qd, tau = random_state(topology, rng)
        tau = rng.normal(size=len(topology.input_names))
        close(F["mass_matrix"](q, p).full(), num.mass_matrix(q), "M")
        close(F["bias"](q, qd, p).full().ravel(), num.bias_forces(q, qd), "C")
        close(F["fd"](q, qd, tau, p).full().ravel(), num.forward_dynamics(q, qd, tau), "qdd")
        close(F["fd_composite"](q, qd, tau, p).full().ravel(), num.forward_dynamics(q, qd, tau),
              "qdd composite")  # fmt: skip
        close(F["jacobian"](q, p).full(), num.tip_jacobian(q), "J")
        close(F["mass_matrix"](q, p).full(), pin_ref.mass_matrix(q), "M vs Pinocchio")
        close(F["fd"](q, qd, tau, p).full().ravel(), pin_ref.forward_dynamics(q, qd, tau),
              "qdd vs Pinocchio")  # fmt: skip
        close(F["jacobian"](q, p).full(), pin_ref.tip_jacobian(q), "J vs Pinocchio")
        kin, pot = (float(v) for v in F["energy"](q, qd, p))
        close(np.array([kin, pot]), np.array(num.energy(q, qd)), "energy")


def test_base_body_must_be_an_earlier_link() -> None:
    data = yaml.safe_load((EXAMPLES / "torso_two_arms.yaml").read_text())
    data["arms"][0]["base"] = {"body": "l_elbow"}
    from soagen.model.topology import TopologyError

    with pytest.raises(TopologyError, match="not a link of an earlier arm"):
        parse_topology(yaml.safe_dump(data), "t.yaml")
