"""Built CasADi functions of random topologies, cached per seed for the whole test run."""

from __future__ import annotations

from functools import cache

import casadi as ca

from soagen.codegen.build import casadi_functions
from soagen.model.parse import parse_topology
from soagen.model.topology import Topology
from tests.random_topologies import random_topology_yaml


@cache
def random_model(seed: int) -> tuple[Topology, dict[str, ca.Function]]:
    """The topology of ``random_topology_yaml(seed)`` and its generated functions."""
    topology = parse_topology(random_topology_yaml(seed), f"random_{seed}.yaml")
    return topology, casadi_functions(topology)
