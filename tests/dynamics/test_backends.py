"""The same operator code over SymPy and over CasADi SX gives the same numbers.

tree.py is written once over soagen.dynamics.algebra; here its SymPy build (exact rationals,
lambdified) is evaluated against its CasADi build on small random topologies, and the
simplified equations of the SymPy back end against the CasADi functions. Agreement
reached: ~1e-14 relative (tolerance 1e-11).
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
import sympy as sp

from soagen.codegen.equations import equations_of_motion
from soagen.codegen.symbolic import symbolic_model
from soagen.dynamics import joint_forces as jf
from soagen.dynamics import tree as td
from soagen.dynamics.algebra import SymPy
from soagen.model.parse import load_topology, parse_topology
from tests.conftest import EXAMPLES
from tests.random_topologies import random_state, random_topology_yaml
from tests.symbolic_cache import random_model

N_SMALL = 6


@cache
def small_seeds() -> list[int]:
    """Seeds of random topologies with at most 4 DOF (SymPy stays fast there).

    Found when first needed, not at import: collecting this file parses or builds nothing.
    """
    seeds = [
        s for s in range(60) if parse_topology(random_topology_yaml(s), f"random_{s}.yaml").nv <= 4
    ]
    return seeds[:N_SMALL]


def sympy_functions(topology, with_aba: bool = False):  # type: ignore[no-untyped-def]
    """Lambdified (M, C, T[, qdd by ABA]) of the SymPy build, inputs (q, qd, tau, p).

    SymPy's ABA (symbolic divisions by the articulated inertias) grows fast with DOF;
    it is exercised on the 2-DOF example only.
    """
    alg = SymPy()
    model = symbolic_model(topology, alg)
    T = jf.joint_forces(alg, topology, model.q, model.qd, model.tau, model.env)
    outputs = [td.mass_matrix(alg, model.tree), td.bias_forces(alg, model.tree), T]
    if with_aba:
        outputs.append(td.forward_dynamics_aba(alg, model.tree, T))
    args = [list(model.q), list(model.qd), list(model.tau), list(model.p)]
    return sp.lambdify(args, outputs, modules="numpy", cse=True)


def test_there_are_small_topologies() -> None:
    assert len(small_seeds()) == N_SMALL


@pytest.mark.parametrize("index", range(N_SMALL))
def test_sympy_build_matches_casadi_build(index: int) -> None:
    seed = small_seeds()[index]
    topology, F = random_model(seed)
    f = sympy_functions(topology)
    p = [par.default for par in topology.parameters]
    rng = np.random.default_rng(seed)
    for _ in range(3):
        q, qd, tau = random_state(topology, rng)
        M, C, T = (np.asarray(v, dtype=float) for v in f(q, qd, tau, p))
        np.testing.assert_allclose(M, F["mass_matrix"](q, p).full(), rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(
            C.ravel(), F["bias"](q, qd, p).full().ravel(), rtol=1e-11, atol=1e-11
        )
        qdd = np.linalg.solve(M, T.ravel() - C.ravel())
        np.testing.assert_allclose(
            qdd, F["fd"](q, qd, tau, p).full().ravel(), rtol=1e-10, atol=1e-10
        )


def test_sympy_articulated_body_matches_casadi() -> None:
    from soagen.codegen.build import casadi_functions

    topology = load_topology(EXAMPLES / "double_pendulum.yaml")
    F = casadi_functions(topology)
    f = sympy_functions(topology, with_aba=True)
    p = [par.default for par in topology.parameters]
    q, qd, tau = np.array([0.3, -1.1]), np.array([0.7, 2.0]), np.array([0.4])
    qdd = np.asarray(f(q, qd, tau, p)[3], dtype=float).ravel()
    np.testing.assert_allclose(qdd, F["fd"](q, qd, tau, p).full().ravel(), rtol=1e-12)


def test_simplified_equations_match_casadi() -> None:
    """The printed (simplified) equations of the double pendulum are the model's own."""
    from soagen.codegen.build import casadi_functions

    topology = load_topology(EXAMPLES / "double_pendulum.yaml")
    F = casadi_functions(topology)
    M, C, T, _ = equations_of_motion(topology)
    model = symbolic_model(topology, SymPy())
    args = [list(model.q), list(model.qd), list(model.tau), list(model.p)]
    f = sp.lambdify(args, [M, C, T], modules="numpy")
    p = [par.default for par in topology.parameters]
    rng = np.random.default_rng(7)
    q, qd, tau = rng.normal(size=2), rng.normal(size=2), rng.normal(size=1)
    M_s, C_s, T_s = (np.asarray(v, dtype=float) for v in f(q, qd, tau, p))
    np.testing.assert_allclose(M_s, F["mass_matrix"](q, p).full(), rtol=1e-13)
    np.testing.assert_allclose(C_s.ravel(), F["bias"](q, qd, p).full().ravel(), rtol=1e-13)
    np.testing.assert_allclose(
        T_s.ravel(), F["joint_forces"](q, qd, tau, p).full().ravel(), rtol=1e-13
    )


def test_sympy_rolling_disc_matches_casadi() -> None:
    """A rolling base (contact points in q) over both back ends: M and C agree."""
    from soagen.codegen.build import build_model
    from soagen.model.parse import parse_topology

    text = """
name: rolling_disc
arms:
  - name: disc
    base: {rolling: {radius: 0.3}}
    links:
      - {name: wheel, joint: {type: spherical, sequence: zxy}, mass: 2.0,
         inertia: {ixx: 0.045, iyy: 0.09, izz: 0.045}}
"""
    topology = parse_topology(text, "disc.yaml")
    F, f = build_model(topology).functions, sympy_functions(topology)
    rng = np.random.default_rng(5)
    for _ in range(3):
        q, qd = rng.uniform(-1, 1, 5), rng.normal(size=3)
        M, C, _ = (np.asarray(v, dtype=float) for v in f(q, qd, [], []))
        np.testing.assert_allclose(M, F["mass_matrix"](q, []).full(), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(C.ravel(), F["bias"](q, qd, []).full().ravel(), rtol=1e-12,
                                   atol=1e-12)  # fmt: skip
