"""Generated reactions against references: revolute grasps, base wrenches, self-stresses.

* Revolute grasps (tests/dynamics/test_grasp_types.py's five_bar_revolute and spatial_revolute,
  there checked on the numeric reference only): the generated qdd and grasp wrenches
  against soagen.reference.numeric_closure's KKT solution (wrenches with the load welded to its
  first grasp, as the model carries it); reached 2e-13 (tol 1e-9).
* ``base_wrenches``: against the numeric reference's base reactions (Newton-Euler of the
  tree with the KKT motion and the minimum-norm grasp wrenches), NaN exactly at the
  entries model.json names indeterminate; reached 3e-13 (tol 1e-9); for a tree also
  against Pinocchio's RNEA joint force of the first joint, 1e-12.
* Self-stress directions (``closure.self_stress``, 9 significant digits, at the recorded
  pose): unit norm, G^T s = 0 over the closure and lock rows (reached 2.5e-10: the
  rounding of s and of the pose; tol 1e-8), and the reaction entries that a
  self-stress moves in the reference at that pose are exactly the indeterminate ones.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from soagen.codegen.build import BuiltModel, build_model
from soagen.model.parse import load_topology
from soagen.model.topology import Topology
from soagen.reference.numeric import NumericModel
from soagen.reference.numeric_closure import ClosedChainNumeric
from soagen.validate import indeterminate_masks
from tests.checks import assert_close
from tests.conftest import EXAMPLES
from tests.reference_checks import defaults


@cache
def example(name: str) -> tuple[Topology, BuiltModel]:
    topology = load_topology(EXAMPLES / f"{name}.yaml")
    return topology, build_model(topology)


@cache
def revolute(name: str) -> tuple[Topology, BuiltModel, list[tuple[np.ndarray, ...]]]:
    """A revolute-grasp topology of test_grasp_types, its model and 4 consistent states."""
    from tests.dynamics.test_grasp_types import pair

    mechanism = pair(name)
    topology = mechanism.modified
    states = [(q, qd, tau) for _, _, tau, q, qd in mechanism.states(seed=11, count=4)]
    return topology, build_model(topology), states


@pytest.mark.parametrize("name", ["five_bar_revolute", "spatial_revolute"])
def test_revolute_grasps_match_the_kkt_reference(name: str) -> None:
    """The generated qdd and grasp wrenches with revolute grasps (tol 1e-9)."""
    topology, built, states = revolute(name)
    assert any(g.kind == "revolute" for load in topology.loads for g in load.grasps)
    F, p, ref = built.functions, defaults(topology), ClosedChainNumeric(topology)
    mask = indeterminate_masks(built, topology)["grasp_wrenches"]
    for q, qd, tau in states:
        qdd_ref, _, welded = ref.forward_dynamics_welded(q, qd, tau)
        assert_close(F["fd"](q, qd, tau, p).full().ravel(), qdd_ref, 1e-9, "qdd")
        wrenches = F["grasp_wrenches"](q, qd, tau, p).full()  # (6, grasps)
        assert_close(wrenches, welded.T, 1e-9, "grasp wrenches", indeterminate=mask)
        grasps = [g for load in topology.loads for g in load.grasps]
        arms = [arm.name for arm in topology.arms]
        R_tips = F["kinematics"](q, qd, p)[3].full()  # (3, 3 arms)
        for i, g in enumerate(grasps):
            if g.kind == "revolute":  # no torque about the hinge (the tip's z axis)
                axis, torque = R_tips[:, 3 * arms.index(g.arm) + 2], wrenches[:3, i]
                along = np.abs(axis) > 1e-12  # those torque entries must be determinate
                assert np.isfinite(torque[along]).all()
                assert abs(axis[along] @ torque[along]) < 1e-9 * max(1.0, np.abs(wrenches).max())


BASE_EXAMPLES = ["double_pendulum", "torso_two_arms", "five_bar", "two_arms_bar",
                 "two_arms_box", "two_wheeled_cart"]  # fmt: skip


@pytest.mark.parametrize("name", BASE_EXAMPLES)
def test_base_wrenches_match_the_reference_base_reactions(name: str) -> None:
    """``base_wrenches`` against the numeric reference, NaN exactly where indeterminate."""
    topology, built = example(name)
    F, p = built.functions, defaults(topology)
    mask = indeterminate_masks(built, topology)["base_wrenches"]
    rng = np.random.default_rng(5)
    if topology.loads:
        ref = ClosedChainNumeric(topology)
        states = []
        for _ in range(4):
            q, qd = ref.project_consistent(rng.uniform(-0.3, 0.3, ref.nq), rng.normal(size=ref.nv))
            states.append((q, qd, rng.normal(size=len(topology.input_names))))
        reference = ref.base_wrenches
    else:
        tree = NumericModel(topology)
        n = len(topology.position_names)
        states = [(rng.uniform(-1, 1, n), rng.normal(size=n),
                   rng.normal(size=len(topology.input_names))) for _ in range(4)]  # fmt: skip
        reference = tree.base_wrenches
    for q, qd, tau in states:
        generated = F["base_wrenches"](q, qd, tau, p).full()
        assert_close(generated, reference(q, qd, tau), 1e-9, name, indeterminate=mask)


def test_tree_base_wrench_is_pinocchios_first_joint_force() -> None:
    """The double pendulum's base wrench = pin.rnea's force through joint 1 (tol 1e-12)."""
    import pinocchio as pin

    from tests.peers.pin_model import build_pin_reference

    topology, built = example("double_pendulum")
    F, p = built.functions, defaults(topology)
    ref = build_pin_reference(topology)
    rng = np.random.default_rng(6)
    for _ in range(4):
        q, qd, tau = rng.uniform(-1, 1, 2), rng.normal(size=2), rng.normal(size=1)
        qdd = F["fd"](q, qd, tau, p).full().ravel()
        pin.rnea(ref.model, ref.data, q, qd, qdd)
        pin.forwardKinematics(ref.model, ref.data, q)
        R = ref.data.oMi[1].rotation
        f = ref.data.f[1]
        expected = np.r_[R @ f.angular, R @ f.linear][:, None]
        assert_close(F["base_wrenches"](q, qd, tau, p).full(), expected, 1e-12, "F_base")


SELF_STRESSED = ["five_bar", "two_wheeled_cart"]


@pytest.mark.parametrize("name", SELF_STRESSED)
def test_self_stress_directions(name: str) -> None:
    """Unit norm, G^T s = 0 at the recorded pose, and the indeterminate entries along s."""
    topology, built = example(name)
    report, F, p = built.closure, built.functions, defaults(topology)
    assert report is not None and report.self_stress
    pose = report.poses[0]
    G_closure = F["closure"](pose, p)[1].full()  # closure rows over the state columns
    n_locks = report.n_rows - G_closure.shape[0]
    state = list(topology.state_dofs)
    locks = np.zeros((n_locks, len(state)))  # lock rows e_k: zero on the state columns
    for i, k in enumerate(topology.pseudo_dofs):
        if k in state:
            locks[i, state.index(k)] = 1.0
    G = np.vstack([locks, G_closure])
    S = np.array(report.self_stress).T  # (rows, n_self)
    assert S.shape == (report.n_rows, report.n_rows - report.rank)
    np.testing.assert_allclose(np.linalg.norm(S, axis=0), 1.0, atol=1e-9)
    residual = float(np.abs(G.T @ S).max()) / max(1.0, float(np.abs(G).max()))
    assert residual < 1e-8, residual  # reached 2.5e-10 (the cart; five_bar 0)
    # the reference at the same pose: which reaction entries a self-stress moves
    ref = ClosedChainNumeric(topology)
    masks = indeterminate_masks(built, topology)
    assert ref.n_constraints - ref.constraint_rank(pose) == S.shape[1]
    moved = np.abs(ref.base_wrench_self_stresses(pose)).max(axis=0) > 1e-9
    assert np.array_equal(moved, masks["base_wrenches"])
    if topology.contact_names:
        moved = np.abs(ref.contact_force_self_stresses(pose)).max(axis=0) > 1e-9
        assert np.array_equal(moved, masks["contact_forces"])
    stresses = ref.self_stresses(pose)
    effects = np.abs(stresses).max(axis=1).reshape(-1, 6).T > 1e-9  # (6, grasps)
    assert np.array_equal(effects, masks["grasp_wrenches"])
