"""Generated closed-chain models against independent numerical solutions.

For every example with loads: soagen's six-step constrained dynamics (constraints.py over
the CasADi algebra) against soagen.reference.numeric_closure (a dense KKT / least-squares solve over
all joints with the load as a free body, independent numpy code) and against Pinocchio's
loop-closure dynamics, at random consistent states made by the reference's own Newton
projection. Reached (10 states each): qdd <= 3.7e-13 relative (tolerance 1e-9), grasp
wrenches <= 8.7e-14 (tolerance 1e-8); pseudo-joint torques against inverse dynamics of
the numeric tree with the pseudo joints released, 1e-9.
"""

from __future__ import annotations

from dataclasses import replace
from functools import cache
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from soagen.codegen.build import BuiltModel, build_model
from soagen.model.parse import load_topology
from soagen.model.topology import Topology
from soagen.reference.numeric import NumericModel
from soagen.reference.numeric_closure import ClosedChainNumeric
from tests.checks import assert_close, energy_drift, largest
from tests.conftest import EXAMPLES
from tests.peers.pin_model import build_pin_closed_chain

CLOSED = [
    "five_bar",
    "two_arms_box",
    "two_arms_bar",
    "three_leg_platform",
    "three_arms_load",
    "two_pandas_box",
    "two_arms_box_mpc",  # last: the others keep their seeds (CLOSED.index)
]
EXPECTED_DOF = {  # joints, pseudo, dependent, independent
    "five_bar": (5, 0, 3, 2),
    "two_arms_box": (12, 0, 6, 6),
    "two_arms_box_mpc": (12, 0, 6, 6),
    "two_arms_bar": (8, 4, 6, 2),
    "three_leg_platform": (15, 0, 12, 3),
    "three_arms_load": (18, 0, 12, 6),
    "two_pandas_box": (14, 0, 6, 8),
}


@cache
def model(name: str) -> tuple[Topology, BuiltModel]:
    topology = load_topology(EXAMPLES / f"{name}.yaml")
    return topology, build_model(topology)


def consistent_states(topology: Topology, seed: int, n: int = 4):  # type: ignore[no-untyped-def]
    """Random (q, qd, tau) on the constraint manifold, by the numeric reference."""
    ref = ClosedChainNumeric(topology)
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q, qd = ref.project_consistent(0.1 * rng.normal(size=ref.nv), rng.normal(size=ref.nv))
        yield q, qd, rng.normal(size=len(topology.input_names))


def rel_close(actual: np.ndarray, expected: np.ndarray, rtol: float, what: str) -> None:
    """|actual - expected| <= rtol max(1, |expected|); any non-finite entry fails."""
    assert_close(actual, expected, rtol, what)


@pytest.mark.parametrize("name", CLOSED)
def test_dof_counts_from_the_rank_analysis(name: str) -> None:
    from soagen.codegen.emit import dof_counts

    topology, built = model(name)
    dof = dof_counts(topology, built.closure)
    assert (dof["joints"], dof["pseudo"], dof["dependent"], dof["independent"]) == (
        EXPECTED_DOF[name]
    )


def test_planar_loop_reports_its_redundant_rows() -> None:
    _, built = model("five_bar")
    assert built.closure is not None
    assert set(built.closure.redundant) == {
        "pin_body.right.wx", "pin_body.right.wy", "pin_body.right.vz",
    }  # fmt: skip
    assert len(built.closure.self_stress) == 3


@pytest.mark.parametrize("name", CLOSED)
def test_accelerations_match_kkt_and_pinocchio(name: str) -> None:
    topology, built = model(name)
    F, p = built.functions, [par.default for par in topology.parameters]
    ref, pin_ref = ClosedChainNumeric(topology), build_pin_closed_chain(topology)
    for q, qd, tau in consistent_states(topology, seed=CLOSED.index(name)):
        qdd = F["fd"](q, qd, tau, p).full().ravel()
        qdd_kkt, _, _ = ref.forward_dynamics(q, qd, tau)
        qdd_pin, _ = pin_ref.forward_dynamics(q, qd, tau, mu=1e-2, max_iter=200)
        rel_close(qdd, qdd_kkt, 1e-9, "qdd vs KKT")
        rel_close(qdd, qdd_pin, 1e-9, "qdd vs Pinocchio")


@pytest.mark.parametrize("name", CLOSED)
def test_grasp_wrenches_give_the_same_constraint_forces(name: str) -> None:
    """Wrenches agree with the reference where determinate and are NaN exactly where not.

    A self-stress (redundant rows) leaves some entries indeterminate: model.json names
    them, the function returns NaN there, and every other entry is the reference's.
    """
    topology, built = model(name)
    F, p = built.functions, [par.default for par in topology.parameters]
    ref = ClosedChainNumeric(topology)
    assert built.closure is not None
    labels = [
        f"F_grasp.{load.name}.{g.arm}.{c}"
        for load in topology.loads
        for g in load.grasps
        for c in ("tx", "ty", "tz", "fx", "fy", "fz")
    ]
    unknown = np.array([label in built.indeterminate for label in labels]).reshape(-1, 6)
    assert unknown.any() == bool(built.closure.redundant)
    for q, qd, tau in consistent_states(topology, seed=10 + CLOSED.index(name), n=3):
        wrenches = F["grasp_wrenches"](q, qd, tau, p).full().T  # (grasps, 6)
        _, _, welded = ref.forward_dynamics_welded(q, qd, tau)
        assert np.array_equal(np.isnan(wrenches), unknown), "NaN exactly where indeterminate"
        rel_close(wrenches[~unknown], welded[~unknown], 1e-8, "determinate grasp wrenches")


def released(topology: Topology) -> Topology:
    """The topology with its pseudo joints as free joints of their motion."""
    arms = tuple(
        replace(arm, links=tuple(
            replace(link, joint=replace(link.joint, kind=link.joint.motion, stiffness=(0.0,),
                                        rest=(0.0,), damping=(0.0,)))
            if link.joint.kind == "pseudo" else link
            for link in arm.links
        ))
        for arm in topology.arms
    )  # fmt: skip
    return replace(topology, arms=arms)


def test_pseudo_joint_torques_are_the_internal_torques() -> None:
    """Inverse dynamics of the released tree under the reference's motion and wrenches."""
    topology, built = model("two_arms_bar")
    F, p = built.functions, [par.default for par in topology.parameters]
    free = NumericModel(released(topology))
    ref = ClosedChainNumeric(topology)
    real, pseudo = list(topology.state_dofs), list(topology.pseudo_dofs)
    for q, qd, tau in consistent_states(topology, seed=3, n=3):
        qdd, _, wrenches = ref.forward_dynamics(q, qd, tau)
        q_t, qd_t, qdd_t = (np.zeros(topology.nv) for _ in range(3))
        q_t[real], qd_t[real], qdd_t[real] = q, qd, qdd
        T_needed = free.inverse_dynamics(q_t, qd_t, qdd_t, tip_wrenches=wrenches)
        T_pseudo = F["pseudo_torques"](q, qd, tau, p).full().ravel()
        rel_close(T_pseudo, T_needed[pseudo], 1e-9, "pseudo-joint torques")


@pytest.mark.parametrize("name", ["five_bar", "two_arms_box"])
def test_undamped_closed_chain_conserves_energy(name: str) -> None:
    """2 s of DOP853 (rtol = atol = 1e-11) on the generated ode, no projection.

    Seen: relative energy drift <= 2e-10, closure residual <= 2e-11.
    """
    topology, built = model(name)
    F, p, n = (
        built.functions,
        [par.default for par in topology.parameters],
        len(topology.state_dofs),
    )
    q0, qd0, _ = next(consistent_states(topology, seed=99, n=1))
    u = np.zeros(len(topology.actuated_dofs))
    sol = solve_ivp(lambda _t, x: F["ode"](x, u, p).full().ravel(), (0.0, 2.0),
                    np.concatenate([q0, qd0]), method="DOP853", rtol=1e-11, atol=1e-11,
                    t_eval=np.linspace(0.0, 2.0, 21))  # fmt: skip
    assert sol.success
    energy = [float(sum(F["energy"](x[:n], x[n:], p))) for x in sol.y.T]
    kinetic = [float(F["energy"](x[:n], x[n:], p)[0]) for x in sol.y.T]
    drift = energy_drift(energy, kinetic)
    residual = largest(np.abs(F["closure"](x[:n], p)[0].full()).max() for x in sol.y.T)
    assert drift < 1e-8, f"energy drift {drift:.1e}"
    assert residual < 1e-9, f"closure residual {residual:.1e}"


def test_closure_acceleration_is_satisfied() -> None:
    """d/dt (G qd) = 0 along the generated motion, with G from the closure function (AD)."""
    topology, built = model("three_leg_platform")
    F, p = built.functions, [par.default for par in topology.parameters]
    n = len(topology.state_dofs)
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    G = F["closure"](q, p)[1]
    Gqd = ca.Function("Gqd", [q, qd], [ca.jacobian(G @ qd, q) @ qd, G])
    for qv, qdv, tau in consistent_states(topology, seed=5, n=3):
        qdd = F["fd"](qv, qdv, tau, p).full().ravel()
        Gdot_qd, Gv = (m.full() for m in Gqd(qv, qdv))
        assert np.abs(Gdot_qd.ravel() + Gv @ qdd).max() < 1e-9


def test_examples_list_is_complete() -> None:
    with_loads = {p.stem for p in Path(EXAMPLES).glob("*.yaml") if "loads:" in p.read_text()}
    # the rolling ones have their own test files (test_two_wheeled_cart, test_four_wheel_vehicle)
    assert with_loads == set(CLOSED) | {"two_wheeled_cart", "four_wheel_vehicle"}


def test_docs_closed_chain_examples_build() -> None:
    """Every docs/topology.md example with loads or pseudo joints builds and validates."""
    import re

    from soagen.model.parse import parse_topology
    from soagen.validate import validate

    docs = (Path(__file__).resolve().parents[1] / "docs" / "topology.md").read_text()
    built = 0
    for block in re.findall(r"```yaml\n(.*?)```", docs, re.S):
        topology = parse_topology(block, "docs.yaml")
        if topology.loads or topology.pseudo_dofs:
            worst = validate(topology, build_model(topology), states=3, duration=0.05).worst()
            assert worst < 1e-9, f"{topology.name}: {worst:.1e}"
            built += 1
    assert built == 3


def test_a_grasp_flipped_by_180_degrees_is_reported() -> None:
    """vee(E - E^T) vanishes at a half turn; the alignment check catches it."""
    import yaml

    from soagen.dynamics.analysis import ClosureError
    from soagen.model.parse import parse_topology

    data = yaml.safe_load((EXAMPLES / "two_arms_box.yaml").read_text())
    data["loads"][0]["grasps"][1]["rpy"] = [float(np.pi), 0, 0]
    with pytest.raises(ClosureError, match="turned by more than 90 degrees"):
        build_model(parse_topology(yaml.safe_dump(data), "flipped.yaml"))
