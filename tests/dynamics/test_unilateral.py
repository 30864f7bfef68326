"""Unilateral joint springs (contacts): they push only, and only while q < rest.

A 1 kg block on a vertical slider whose spring (1e4 N/m, rest 0) is the ground: dropped
from 0.1 m it bounces. Checked: the force law at hand-picked states, the generated model
against the independent numpy reference and the SymPy build, energy across the impacts
and the deepest compression against m g (h + d) = k d^2 / 2.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from soagen.codegen.build import build_model
from soagen.codegen.symbolic import symbolic_model
from soagen.dynamics import joint_forces as jf
from soagen.dynamics import tree as td
from soagen.dynamics.algebra import SymPy
from soagen.model.parse import parse_topology
from soagen.model.topology import TopologyError
from soagen.reference.numeric import NumericModel

BLOCK = """
name: block
arms:
  - name: block
    links:
      - name: block
        joint: {type: prismatic, axis: [0, 0, 1], unilateral: true, stiffness: K,
                damping: C}
        mass: 1.0
        inertia: {ixx: 0.01, iyy: 0.01, izz: 0.01}
parameters:
  K: {value: 10000.0, unit: N/m}
  C: {value: 0.0, unit: N s/m}
"""
K, G = 1e4, 9.81


@pytest.fixture(scope="module")
def block():  # type: ignore[no-untyped-def]
    topology = parse_topology(BLOCK, "block.yaml")
    return topology, build_model(topology).functions


@pytest.mark.parametrize(
    ("q", "qd", "c", "force"),
    [
        (0.05, -1.0, 50.0, 0.0),  # in flight: neither spring nor damper acts
        (-0.01, -1.0, 50.0, 100.0 + 50.0),  # pressed and pressing: k d + c |qd|
        (-0.001, 10.0, 50.0, 0.0),  # pressed but leaving fast: the damper may not pull
        (-0.02, 0.0, 0.0, 200.0),
    ],
)
def test_force_law(block, q: float, qd: float, c: float, force: float) -> None:  # type: ignore[no-untyped-def]
    _, F = block
    T = float(F["joint_forces"]([q], [qd], [], [K, c]))
    assert T == pytest.approx(force, abs=1e-12)


def test_matches_numeric_reference_and_sympy(block) -> None:  # type: ignore[no-untyped-def]
    topology, F = block
    rng = np.random.default_rng(4)
    alg = SymPy()
    model = symbolic_model(topology, alg)
    T = jf.joint_forces(alg, topology, model.q_tree, model.qd_tree, model.tau, model.env)
    energy = td.potential_energy(alg, topology, model.tree, model.q_tree, model.env)
    f = sp.lambdify([list(model.q), list(model.qd), list(model.p)], [T, energy], "numpy")
    for _ in range(20):
        q, qd, c = rng.uniform(-0.02, 0.02, 1), rng.normal(size=1), rng.uniform(0, 80)
        ref = NumericModel(topology, {"K": K, "C": c})
        qdd = F["fd"](q, qd, [], [K, c]).full().ravel()
        expected = ref.forward_dynamics(q, qd, [])
        np.testing.assert_allclose(qdd, expected, rtol=1e-13, atol=1e-12)
        T_sym, pot_sym = f(q, qd, [K, c])
        T_gen = float(F["joint_forces"](q, qd, [], [K, c]))
        assert float(np.asarray(T_sym, float).ravel()[0]) == pytest.approx(T_gen, abs=1e-12)
        pot = float(F["energy"](q, qd, [K, c])[1])
        assert pot == pytest.approx(ref.energy(q, qd)[1], abs=1e-12)
        assert float(pot_sym) == pytest.approx(pot, abs=1e-12)


def test_bouncing_conserves_energy_and_compresses_as_by_hand(block) -> None:  # type: ignore[no-untyped-def]
    _, F = block
    ode, energy = F["ode"], F["energy"]

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        return ode(x, [], [K, 0.0]).full().ravel()

    def turning(_t: float, x: np.ndarray) -> float:  # qd = 0: top of a flight or bottom
        return x[1]

    h = 0.1
    sol = solve_ivp(rhs, (0.0, 1.0), [h, 0.0], method="DOP853", rtol=1e-12, atol=1e-12,
                    max_step=1e-3, events=turning)  # fmt: skip
    E = np.array([float(sum(energy(x[:1], x[1:], [K, 0.0]))) for x in sol.y.T])
    drift = float(np.abs(E - E[0]).max() / abs(E[0]))
    assert drift < 1e-9  # seen 4.3e-11 over three bounces (DOP853, rtol 1e-12)
    depth = (G + math.sqrt(G**2 + 2 * K * G * h)) / K  # m g (h + d) = k d^2 / 2, m = 1
    bottoms = [x[0] for x in sol.y_events[0] if x[0] < 0]
    assert bottoms and max(abs(-b - depth) for b in bottoms) < 1e-9 * depth  # seen 1.8e-11
    assert (sol.y[0] > 0.05).sum() > 0 and (sol.y[0] < 0).sum() > 0  # it flies and presses


def test_unilateral_needs_a_one_dof_joint() -> None:
    text = BLOCK.replace("type: prismatic, axis: [0, 0, 1],", "type: spherical,")
    with pytest.raises(TopologyError, match="a spherical joint cannot be unilateral"):
        parse_topology(text, "block.yaml")
