"""soagen.reference.numeric_closure against Pinocchio's loop-closure dynamics, and against physics.

Two closed chains, written below as topology YAML:

* ``DUAL_ARM_BOX``: two 6R arms holding a box. Free-load constraint Jacobian ``G`` is
  12 x 18 of full row rank; in Pinocchio's welded view 6 closure rows on 12 joints (6 DOF).
* ``PLANAR_BAR``: two 3R arms, every axis along z, holding a light bar in the xy-plane.
  The out-of-plane closure rows vanish identically: ``G`` has rank 9 of 12 (three
  self-stresses), the welded closure rank 3 of 6 (redundant).

Pinocchio carries each load on its first grasp's arm (a fixed placement) and closes the
further grasps with ``CONTACT_6D`` constraints (``tests.peers.pin_model``). Its
minimum-norm multipliers therefore minimise the norm of the further grasps' wrenches only
(``ClosedChainNumeric.forward_dynamics_welded``), while ``forward_dynamics`` minimises
over all grasps; the two differ by a self-stress when ``G`` is rank deficient.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from soagen.model.parse import load_topology, parse_topology
from soagen.model.topology import Topology
from soagen.reference.numeric import NumericModel
from soagen.reference.numeric_closure import ClosedChainNumeric
from soagen.reference.spatial_np import rot_axis, so3_log
from tests.peers.pin_model import (
    PinClosedChain,
    build_pin_closed_chain,
    build_pin_reference,
)
from tests.random_topologies import random_state, random_topology_yaml

RTOL = 1e-10  # requested 1e-8; reached ~1e-14 on both chains
N_STATES = 10
PI = "3.141592653589793"

_ARM_6R = """
  - name: {name}
    base: {{position: {base}, rpy: {rpy}}}
    links:
      - name: {name}1
        joint: {{type: revolute, axis: [0, 0, 1], actuated: true, damping: d}}
        offset: [0, 0, 0.1]
        mass: 2.0
        com: [0, 0, 0.05]
        inertia: {{ixx: 0.01, iyy: 0.01, izz: 0.005}}
      - name: {name}2
        joint: {{type: revolute, axis: [0, 1, 0], actuated: true, damping: d, stiffness: k}}
        offset: [0, 0, 0.2]
        mass: 1.8
        com: [0.01, 0, 0.15]
        inertia: {{ixx: 0.015, iyy: 0.015, izz: 0.003, ixz: 0.001}}
      - name: {name}3
        joint: {{type: revolute, axis: [0, 1, 0], actuated: true, damping: d}}
        offset: [0.02, 0, 0.35]
        mass: 1.2
        com: [0, 0.01, 0.12]
        inertia: {{ixx: 0.008, iyy: 0.008, izz: 0.002}}
      - name: {name}4
        joint: {{type: revolute, axis: [0, 0, 1], actuated: true, damping: d}}
        offset: [0, 0, 0.3]
        mass: 0.6
        com: [0, 0, 0.03]
        inertia: {{ixx: 0.001, iyy: 0.001, izz: 0.0008}}
      - name: {name}5
        joint: {{type: revolute, axis: [0, 1, 0], actuated: true, damping: d}}
        offset: [0, 0, 0.05]
        mass: 0.5
        com: [0, 0, 0.03]
        inertia: {{ixx: 0.0008, iyy: 0.0008, izz: 0.0005}}
      - name: {name}6
        joint: {{type: revolute, axis: [0, 0, 1], actuated: true, damping: d}}
        offset: [0, 0, 0.05]
        mass: 0.3
        com: [0, 0.005, 0.02]
        inertia: {{ixx: 0.0003, iyy: 0.0003, izz: 0.0002}}
    tip: {{position: [0, 0, 0.08]}}"""

DUAL_ARM_BOX = (
    """
name: dual_arm_box
gravity: [0, 0, -9.81]
parameters:
  d: {value: 0.1, unit: N m s/rad}
  k: {value: 5.0, unit: N m/rad}
arms:"""
    + _ARM_6R.format(name="left", base="[0, 0.45, 0]", rpy="[0, 0, 0]")
    + _ARM_6R.format(name="right", base="[0, -0.45, 0]", rpy=f"[0, 0, {PI}]")
    + """
loads:
  - name: box
    mass: 2.0
    com: [0.01, 0, 0.02]
    inertia: {ixx: 0.02, iyy: 0.015, izz: 0.025, ixy: 0.001}
    grasps:
      - {arm: left, position: [0, 0.15, 0], rpy: [1.5707963267948966, 0, 0]}
      - {arm: right, position: [0, -0.15, 0], rpy: [-1.5707963267948966, 0, 0]}
"""
)

PLANAR_BAR = f"""
name: planar_bar
gravity: [0, -9.81, 0]
parameters:
  d: {{value: 0.2, unit: N m s/rad}}
arms:
  - name: left
    links:
      - name: l1
        joint: {{type: revolute, axis: [0, 0, 1], actuated: true, damping: d}}
        mass: 1.0
        com: [0.17, 0.01, 0]
        inertia: {{ixx: 0.002, iyy: 0.01, izz: 0.01}}
      - name: l2
        joint: {{type: revolute, axis: [0, 0, 1], actuated: true, damping: d, stiffness: 3.0}}
        offset: [0.35, 0, 0]
        mass: 0.8
        com: [0.15, 0, 0.01]
        inertia: {{ixx: 0.001, iyy: 0.006, izz: 0.006, ixy: 0.0003}}
      - name: l3
        joint: {{type: revolute, axis: [0, 0, 1], damping: d}}
        offset: [0.3, 0, 0]
        mass: 0.3
        com: [0.05, 0, 0]
        inertia: {{ixx: 0.0002, iyy: 0.0004, izz: 0.0004}}
    tip: {{position: [0.1, 0, 0]}}
  - name: right
    base: {{position: [0.7, 0, 0], rpy: [{PI}, 0, 0]}}
    links:
      - name: r1
        joint: {{type: revolute, axis: [0, 0, 1], actuated: true, damping: d}}
        mass: 1.1
        com: [0.16, 0, 0]
        inertia: {{ixx: 0.002, iyy: 0.011, izz: 0.011}}
      - name: r2
        joint: {{type: revolute, axis: [0, 0, 1], actuated: true, damping: d}}
        offset: [0.33, 0, 0]
        mass: 0.7
        com: [0.14, -0.01, 0]
        inertia: {{ixx: 0.001, iyy: 0.005, izz: 0.005}}
      - name: r3
        joint: {{type: revolute, axis: [0, 0, 1], damping: d}}
        offset: [0.3, 0, 0]
        mass: 0.25
        com: [0.05, 0, 0]
        inertia: {{ixx: 0.0002, iyy: 0.0004, izz: 0.0004}}
    tip: {{position: [0.1, 0, 0]}}
loads:
  - name: bar
    mass: 0.3
    com: [0.02, 0.01, 0.03]
    inertia: {{ixx: 0.0005, iyy: 0.003, izz: 0.003, ixz: 0.0002}}
    grasps:
      - {{arm: left, position: [-0.15, 0, 0], rpy: [0, 0, 0]}}
      - {{arm: right, position: [0.15, 0, 0], rpy: [{PI}, 0, {PI}]}}
"""

CHAINS = {
    # name: (YAML, a configuration from which Newton reaches a closed, non-singular pose)
    "dual_arm_box": (DUAL_ARM_BOX, np.tile([-0.5, 0.6, 0.9, 0.3, 0.8, 0.2], 2)),
    "planar_bar": (PLANAR_BAR, np.array([0.8, -1.2, -0.5, -0.8, 1.2, 0.5])),
}
PLANAR_ROWS = [2, 3, 4]  # n_z, f_x, f_y of a [torque; force] wrench in world axes
OUT_OF_PLANE_ROWS = [0, 1, 5]


def assert_close(actual: object, expected: object, rtol: float = RTOL, what: str = "") -> None:
    """``assert_allclose`` with an absolute floor scaled to the size of ``expected``."""
    expected = np.asarray(expected, dtype=float)
    scale = max(1.0, float(np.linalg.norm(expected)))
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale, err_msg=what)


@functools.cache
def _topology(name: str) -> Topology:
    return parse_topology(CHAINS[name][0], f"<{name}>")


@functools.cache
def _chain(name: str) -> ClosedChainNumeric:
    return ClosedChainNumeric(_topology(name))


@functools.cache
def _pin(name: str) -> PinClosedChain:
    return build_pin_closed_chain(_topology(name))


@functools.cache
def _anchor(name: str) -> tuple[float, ...]:
    q, _ = _chain(name).project_consistent(CHAINS[name][1])
    return tuple(q)


def consistent_states(
    name: str, seed: int, count: int = N_STATES
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Random consistent ``(q, qd, tau)`` around the anchor pose, away from singularities.

    The closure rank is checked at every state: full rank 6 for the box, 3 for the bar.
    """
    chain, rng = _chain(name), np.random.default_rng(seed)
    rank = 6 if name == "dual_arm_box" else 3
    out = []
    while len(out) < count:
        q, qd = chain.project_consistent(
            np.array(_anchor(name)) + rng.uniform(-0.3, 0.3, chain.nv), rng.normal(size=chain.nv)
        )
        sv = np.linalg.svd(chain.velocity_constraint(q), compute_uv=False)
        if sv[rank - 1] < 0.05 * sv[0]:  # near a singular grasp configuration: draw again
            continue
        assert sv[rank:].max(initial=0.0) < 1e-12 * sv[0]
        out.append((q, qd, rng.normal(size=len(chain.tree.actuated))))
    return out


# --------------------------------------------------------------------------- NumericModel


@pytest.mark.parametrize("seed", range(10))
def test_tip_bias_accelerations_match_pinocchio(seed: int) -> None:
    import pinocchio as pin

    topology = parse_topology(random_topology_yaml(seed), f"<random {seed}>")
    num, ref = NumericModel(topology), build_pin_reference(topology)
    q, qd, _ = random_state(topology, np.random.default_rng(7000 + seed))
    pin.forwardKinematics(ref.model, ref.data, q, qd, np.zeros(ref.model.nv))
    pin.updateFramePlacements(ref.model, ref.data)
    for fid, got in zip(ref.tip_frames, num.tip_bias_accelerations(q, qd), strict=True):
        acc = pin.getFrameClassicalAcceleration(
            ref.model, ref.data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        assert_close(got, np.concatenate([acc.angular, acc.linear]), rtol=1e-9)


# --------------------------------------------------------------------------- vs Pinocchio


def _check_common(
    name: str, q: np.ndarray, qd: np.ndarray, tau: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Checks for both chains; returns the free and the welded grasp wrenches."""
    chain = _chain(name)
    qdd, alpha, wrenches = chain.forward_dynamics(q, qd, tau)
    qdd_w, alpha_w, wrenches_w = chain.forward_dynamics_welded(q, qd, tau)
    assert_close(qdd_w, qdd, what="qdd welded vs free")
    assert_close(alpha_w, alpha, what="load acceleration welded vs free")
    # the consistent state satisfies the velocity constraints of the free-load system
    v_c = chain.load_velocities(q, qd).reshape(-1)
    g = chain.constraint_jacobian(q)
    assert np.abs(g @ np.concatenate([qd, v_c])).max() < 1e-12
    # the acceleration constraint holds to rounding
    scale = max(1.0, float(np.abs(chain.constraint_bias(q, qd)).max()))
    assert np.abs(chain.acceleration_residual(q, qd, qdd, alpha)).max() < 1e-12 * scale
    # the arm equations M qdd + C + J^T F_t = T hold with F_t = the grasp wrenches
    tip_wrenches = np.zeros((len(_topology(name).arms), 6))
    for grasp, w in zip(chain.grasps, wrenches, strict=True):
        tip_wrenches[grasp.arm] = w
    assert_close(
        chain.tree.inverse_dynamics(q, qd, qdd, tip_wrenches),
        chain.tree.joint_forces(q, qd, tau),
        what="arm equations with the grasp wrenches",
    )
    # both multiplier sets give the same generalized constraint forces G^T lambda
    assert_close(g.T @ wrenches_w.reshape(-1), g.T @ wrenches.reshape(-1), what="G^T lambda")
    return wrenches, wrenches_w


@pytest.mark.parametrize("mu", [0.0, 1e-2])
def test_dual_arm_box_matches_pinocchio(mu: float) -> None:
    """Full rank: unique multipliers, Pinocchio's proximal solver exact with or without mu."""
    chain, ref = _chain("dual_arm_box"), _pin("dual_arm_box")
    for q, qd, tau in consistent_states("dual_arm_box", 11):
        assert chain.constraint_rank(q) == 12
        assert chain.self_stresses(q).shape == (12, 0)
        qdd_ref, wrench_ref = ref.forward_dynamics(q, qd, tau, mu=mu, max_iter=200 if mu else 1)
        qdd, _, wrenches = chain.forward_dynamics(q, qd, tau)
        assert_close(qdd, qdd_ref, what="qdd")
        free, welded = _check_common("dual_arm_box", q, qd, tau)
        assert_close(free, welded, what="unique multipliers")
        assert_close(wrenches[1:], wrench_ref, what="grasp wrench vs Pinocchio")


def test_planar_bar_redundant_matches_pinocchio() -> None:
    """Rank-deficient closure: same motion; minimum-norm wrenches in both conventions."""
    chain, ref = _chain("planar_bar"), _pin("planar_bar")
    for q, qd, tau in consistent_states("planar_bar", 12):
        assert chain.constraint_rank(q) == 9
        stresses = chain.self_stresses(q)
        assert stresses.shape == (12, 3)
        qdd_ref, wrench_ref = ref.forward_dynamics(q, qd, tau, mu=1e-2, max_iter=200)
        qdd, _, _ = chain.forward_dynamics(q, qd, tau)
        assert_close(qdd, qdd_ref, what="qdd")
        free, welded = _check_common("planar_bar", q, qd, tau)
        # Pinocchio's multipliers are the welded-load minimum-norm ones ...
        assert_close(welded[1:], wrench_ref, what="welded wrench vs Pinocchio")
        assert np.abs(wrench_ref[:, OUT_OF_PLANE_ROWS]).max() < 1e-9
        # ... the free-load minimum has no self-stress part, the same in-plane wrenches
        # and differs from the welded one by a self-stress only
        assert np.abs(stresses.T @ free.reshape(-1)).max() < 1e-12
        assert_close(free[1:, PLANAR_ROWS], wrench_ref[:, PLANAR_ROWS], what="in-plane")
        difference = (free - welded).reshape(-1)
        assert_close(difference, stresses @ (stresses.T @ difference), what="self-stress")
        assert np.linalg.norm(free) <= np.linalg.norm(welded) + 1e-12


def test_planar_bar_redundant_rows_do_not_change_the_motion() -> None:
    """Deleting the redundant rows gives a nonsingular KKT with the same solution."""
    chain = _chain("planar_bar")
    nv = chain.nv
    keep = [*range(6), *(6 + r for r in PLANAR_ROWS)]  # grasp 1: all rows; grasp 2: in-plane
    for q, qd, tau in consistent_states("planar_bar", 13, count=4):
        m = np.zeros((nv + 6, nv + 6))
        m[:nv, :nv] = chain.tree.mass_matrix(q)
        m[nv:, nv:] = chain.load_mass_matrix(q)
        g = chain.constraint_jacobian(q)[keep]
        kkt = np.block([[m, g.T], [g, np.zeros((9, 9))]])
        f = chain.tree.joint_forces(q, qd, tau) - chain.tree.bias_forces(q, qd)
        rhs = np.concatenate(
            [f, -chain.load_bias_forces(q, qd), -chain.constraint_bias(q, qd)[keep]]
        )
        solution = np.linalg.solve(kkt, rhs)
        qdd, alpha, _ = chain.forward_dynamics(q, qd, tau)
        assert_close(qdd, solution[:nv], what="qdd")
        assert_close(alpha.reshape(-1), solution[nv : nv + 6], what="load acceleration")


@pytest.mark.parametrize("name", CHAINS)
def test_full_kkt_least_squares_agrees(name: str) -> None:
    """``np.linalg.lstsq`` on the whole (singular if redundant) KKT matrix: same answer."""
    chain = _chain(name)
    nv, nc = chain.nv, chain.n_constraints
    for q, qd, tau in consistent_states(name, 14, count=3):
        m = np.zeros((nv + 6, nv + 6))
        m[:nv, :nv] = chain.tree.mass_matrix(q)
        m[nv:, nv:] = chain.load_mass_matrix(q)
        g = chain.constraint_jacobian(q)
        kkt = np.block([[m, g.T], [g, np.zeros((nc, nc))]])
        f = chain.tree.joint_forces(q, qd, tau) - chain.tree.bias_forces(q, qd)
        rhs = np.concatenate([f, -chain.load_bias_forces(q, qd), -chain.constraint_bias(q, qd)])
        solution = np.linalg.lstsq(kkt, rhs, rcond=1e-10)[0]
        qdd, alpha, wrenches = chain.forward_dynamics(q, qd, tau)
        got = np.concatenate([qdd, alpha.reshape(-1), wrenches.reshape(-1)])
        assert_close(got, solution, rtol=1e-9, what="lstsq KKT")


@pytest.mark.parametrize("name", CHAINS)
def test_energy_matches_pinocchio(name: str) -> None:
    chain, ref = _chain(name), _pin(name)
    for q, qd, _ in consistent_states(name, 15, count=3):
        assert_close(chain.energy(q, qd), ref.reference.energy(q, qd), what="energy")
        (r_wl, p_wl), (r_ref, p_ref) = (
            chain.load_poses(q)[0],
            ref.reference.frame_poses(q, ref.load_frames)[0],
        )
        assert_close(r_wl, r_ref, what="load rotation")
        assert_close(p_wl, p_ref, what="load position")


# --------------------------------------------------------------------------- physics


@pytest.mark.parametrize("name", CHAINS)
def test_energy_conserved_and_closure_drift(name: str) -> None:
    """Undamped, unactuated: the index-1 KKT integrated without Baumgarte terms for 1 s.

    Observed: |dE| ~ 2e-11 J (bar) and ~5e-10 J of 66 J (box); closure residual and
    velocity constraint drift ~1e-11.
    """
    chain = ClosedChainNumeric(_topology(name), {"d": 0.0})
    nv, tau = chain.nv, np.zeros(len(chain.tree.actuated))
    q0, qd0 = chain.project_consistent(
        np.array(_anchor(name)), np.random.default_rng(3).normal(size=nv)
    )

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        return np.concatenate([y[nv:], chain.forward_dynamics(y[:nv], y[nv:], tau)[0]])

    sol = solve_ivp(
        rhs,
        (0.0, 1.0),
        np.concatenate([q0, qd0]),
        method="DOP853",
        rtol=1e-11,
        atol=1e-11,
        t_eval=np.linspace(0.0, 1.0, 11),
    )
    assert sol.success
    e0 = sum(chain.energy(q0, qd0))
    kinetic = [chain.energy(y[:nv], y[nv:])[0] for y in sol.y.T]
    assert max(kinetic) - min(kinetic) > 0.05  # energy is really exchanged
    for y in sol.y.T:
        q, qd = y[:nv], y[nv:]
        assert abs(sum(chain.energy(q, qd)) - e0) < 1e-8
        assert np.abs(chain.closure_residual(q)).max() < 1e-8
        assert np.abs(chain.velocity_constraint(q) @ qd).max() < 1e-8


@pytest.mark.parametrize("name", CHAINS)
def test_closure_jacobian_newton_and_projection(name: str) -> None:
    chain = _chain(name)
    rng = np.random.default_rng(16)
    q = np.array(_anchor(name)) + rng.uniform(-0.3, 0.3, chain.nv)
    jac = chain.closure_jacobian(q)
    h = 1e-6
    numeric = np.column_stack(
        [
            (chain.closure_residual(q + h * e) - chain.closure_residual(q - h * e)) / (2 * h)
            for e in np.eye(chain.nv)
        ]
    )
    assert_close(jac, numeric, rtol=1e-7, what="closure Jacobian")
    q_c, qd_c = chain.project_consistent(q, rng.normal(size=chain.nv))
    assert np.abs(chain.closure_residual(q_c)).max() <= 1e-13
    assert np.abs(chain.velocity_constraint(q_c) @ qd_c).max() < 1e-12
    # on the closed pose, the closure Jacobian has the velocity constraint's null space
    a_mat = chain.velocity_constraint(q_c)
    _, s, vt = np.linalg.svd(a_mat)
    basis = vt[int(np.sum(s > 1e-10 * s[0])) :].T
    assert np.abs(chain.closure_jacobian(q_c) @ basis).max() < 1e-12
    # every grasp gives the same load pose
    tips = chain.tree.tip_poses(q_c)
    r_wl, p_wl = chain.load_poses(q_c)[0]
    for grasp in chain.grasps:
        assert_close(tips[grasp.arm][0], r_wl @ grasp.rotation, rtol=1e-12)
        assert_close(tips[grasp.arm][1], p_wl + r_wl @ grasp.position, rtol=1e-12)


def test_tree_without_loads_is_the_tree() -> None:
    path = Path(__file__).resolve().parents[2] / "examples" / "seven_link_arm.yaml"
    topology = load_topology(path)
    chain, tree = ClosedChainNumeric(topology), NumericModel(topology)
    q, qd, tau = random_state(topology, np.random.default_rng(17))
    qdd, alpha, wrenches = chain.forward_dynamics(q, qd, tau)
    assert_close(qdd, tree.forward_dynamics(q, qd, tau))
    assert alpha.shape == (0, 6) and wrenches.shape == (0, 6)
    assert chain.closure_residual(q).shape == (0,)
    assert chain.constraint_rank(q) == 0
    assert_close(chain.energy(q, qd), tree.energy(q, qd))


@pytest.mark.parametrize("angle", [0.0, 1e-9, 0.3, 2.0, math.pi - 1e-3, math.pi - 1e-9, math.pi])
def test_so3_log(angle: float) -> None:
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    phi = so3_log(rot_axis(axis, angle))
    assert_close(np.linalg.norm(phi), angle, rtol=1e-12)
    assert_close(
        rot_axis(phi / max(np.linalg.norm(phi), 1e-300), np.linalg.norm(phi)),
        rot_axis(axis, angle),
        rtol=1e-12,
    )


def test_single_grasp_is_a_tree_with_the_load_attached() -> None:
    """A load held by one arm only: no closure, the tree carrying the load (pin.aba)."""
    topology = _topology("dual_arm_box")
    load = topology.loads[0]
    single = dataclasses.replace(
        topology, loads=(dataclasses.replace(load, grasps=load.grasps[:1]),)
    )
    chain, ref = ClosedChainNumeric(single), build_pin_closed_chain(single)
    assert chain.n_closure == 0 and len(ref.constraint_models) == 0
    rng = np.random.default_rng(18)
    for _ in range(3):
        q, qd, tau = random_state(single, rng)
        qdd, alpha, wrenches = chain.forward_dynamics(q, qd, tau)
        assert_close(qdd, ref.reference.forward_dynamics(q, qd, tau), what="qdd")
        assert np.abs(chain.acceleration_residual(q, qd, qdd, alpha)).max() < 1e-11
        assert_close(chain.energy(q, qd), ref.reference.energy(q, qd), what="energy")
        # the single grasp's wrench is the load's Newton-Euler wrench at the tip point
        qdd_w, _, wrenches_w = chain.forward_dynamics_welded(q, qd, tau)
        assert_close(qdd_w, qdd)
        assert_close(wrenches_w, wrenches)
        assert chain.constraint_rank(q) == 6


EXAMPLES_WITH_LOADS = [
    path
    for path in sorted((Path(__file__).resolve().parents[2] / "examples").glob("*.yaml"))
    if "loads:" in path.read_text(encoding="utf-8")
    and "rolling:" not in path.read_text(encoding="utf-8")  # Pinocchio has no rolling contact
]


@pytest.mark.parametrize("path", EXAMPLES_WITH_LOADS, ids=lambda p: p.stem)
def test_examples_with_loads_match_pinocchio(path: Path) -> None:
    """Every example with loads (near its zero pose) against Pinocchio, mu = 1e-2."""
    topology = load_topology(path)  # pseudo joints: both references weld them
    chain, ref = ClosedChainNumeric(topology), build_pin_closed_chain(topology)
    rng = np.random.default_rng(19)
    for _ in range(3):
        q, qd = chain.project_consistent(
            0.05 * rng.normal(size=chain.nv), rng.normal(size=chain.nv)
        )
        tau = rng.normal(size=len(chain.tree.actuated))
        qdd, _, _ = chain.forward_dynamics(q, qd, tau)
        qdd_w, _, welded = chain.forward_dynamics_welded(q, qd, tau)
        qdd_ref, wrench_ref = ref.forward_dynamics(q, qd, tau, mu=1e-2, max_iter=200)
        assert_close(qdd, qdd_ref, what="qdd")
        assert_close(qdd_w, qdd_ref, what="qdd welded")
        further = [i for load in chain.loads for i in load.grasps[1:]]
        assert_close(welded[further], wrench_ref, rtol=1e-9, what="welded wrenches")
