"""soagen.reference.reduced_order (paper 000 section III.A) against the KKT reference.

The reduced-order model keeps, per grasp, only the constraint rows along the tip
directions its arm can move in (``R_i``, the range of ``J_i``). It is compared with
:class:`soagen.reference.numeric_closure.ClosedChainNumeric` (every grasp welded, six rows, the load
a free body) at random consistent states (``project_consistent``). Measured here
(numpy + OpenBLAS, seeds as written):

* ``two_arms_box`` (ranks 6, 6): nothing is dropped; qdd, load accelerations and wrenches
  agree to 8e-13 relative (median; max 2e-11 over 20 states, requested 1e-9) at states
  with ``s_min / s_max >= 1e-3``.
* planar bar (two 3R arms, axes along z, planar load; ranks 3, 3): only the out-of-plane
  rows are dropped and they carry no force: agreement <= 1.4e-13. The same arms holding
  the load of ``tests/test_numeric_closure.PLANAR_BAR`` (COM 3 cm out of plane, ``ixz``)
  need out-of-plane grasp moments (0.02 - 0.08 N m): the reduced load tips out of the
  plane and qdd is off by 0.7 - 8 %.
* ``five_bar`` (ranks 2, 3), ``three_leg_platform`` (5, 5, 5), ``two_arms_bar``
  (4, 4, pseudo joints welded): the true grasp wrenches have components along dropped
  directions (norms, 20 states: 1.4e-3 - 2 for the five-bar's left tip, 0.1 - 1.2 for
  the legs, 2.3 - 320 for the bar's wrists), so the reduced model is a different
  mechanism (joint mobility 3 vs 2, 6 vs 3 and 6 vs 2) and its qdd differs by
  6e-4 - 0.35, 6e-3 - 0.08 and 0.13 - 4.1 of max |qdd|. It is, however, exactly the KKT
  solution of the kept rows only (checked to 1e-9), so the discrepancy is the model, not
  the algebra.

Smoothness (module doc of ``soagen.reference.reduced_order``): ``R`` is not unique. At a crossing of
singular values (a platform leg's spherical middle angle through 0) the rows of ``R``
swap, ``|dR|_F = 2.0`` for a 2e-4 rad step, while ``R^T R`` (constant there) and the
reduced qdd (steps of 2.93e-3 on either side and across) are continuous. On a path of
the bar, numpy's ``R`` flipped sign on 100 of 200 arm-steps (``|dR|_F >= 2``) while
``|dP|_F / ds`` stayed 0.5 - 8 and ``P`` and qdd were Lipschitz. Through a rank drop
(``two_arms_box``, left elbow singularity) the KKT qdd is continuous, the reduced one
agrees with it to ~1e-12 relative down to ``s_min / s_max ~ 4e-5`` and then degrades
(2e-4 rad/s^2 at 4e-8, 3e-2 at 4e-9, |qdd| = 140: ``Lambda`` has condition
``(s_max / s_min)^2``); once ``s_min`` is below the threshold the row is dropped and qdd
jumps by 75 rad/s^2 (53 % of |qdd|): the mechanism changed.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from soagen.model.parse import load_topology, parse_topology
from soagen.reference.numeric_closure import ClosedChainNumeric
from soagen.reference.reduced_order import ArmRank, ReducedOrderModel

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
RTOL = 1e-9  # requested; reached ~1e-12 (box) and ~1e-13 (planar bar)
N_STATES = 6

PI = "3.141592653589793"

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
"""Two 3R planar arms (axes along z, gravity in the plane) holding a bar whose COM is 3 cm
out of the plane, with ``ixz``: a copy of ``tests/test_numeric_closure.PLANAR_BAR``."""

PLANAR_LOAD = PLANAR_BAR.replace("com: [0.02, 0.01, 0.03]", "com: [0.02, 0.01, 0]").replace(
    "ixz: 0.0002", "ixy: 0.0002"
)
"""PLANAR_BAR with a planar load: COM in the plane of motion, no ``ixz`` / ``iyz``."""

PLANAR_START = np.array([0.8, -1.2, -0.5, -0.8, 1.2, 0.5])


@functools.cache
def _model(name: str) -> ReducedOrderModel:
    if name == "planar_load":
        return ReducedOrderModel(parse_topology(PLANAR_LOAD, "<planar_load>"))
    if name == "planar_bar":
        return ReducedOrderModel(parse_topology(PLANAR_BAR, "<planar_bar>"))
    return ReducedOrderModel(load_topology(EXAMPLES / f"{name}.yaml"))


def _close(actual: object, expected: object, rtol: float = RTOL) -> float:
    """Largest error of ``actual`` relative to ``max(1, |expected|)`` (like assert_close)."""
    expected = np.asarray(expected, dtype=float)
    scale = max(1.0, float(np.linalg.norm(expected)))
    err = float(np.max(np.abs(np.asarray(actual) - expected), initial=0.0)) / scale
    assert err <= rtol, f"relative error {err:.3g} > {rtol:g}"
    return err


def _states(
    name: str, seed: int, count: int = N_STATES, min_ratio: float = 1e-3
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Random consistent ``(q, qd, tau)`` with every arm's ``s_min / s_max >= min_ratio``.

    Arm ranks are those of the topology away from singular configurations; states closer
    to a singularity than ``min_ratio`` are drawn again (see the rank-drop test for them).
    """
    model = _model(name)
    chain, rng = model.closure, np.random.default_rng(seed)
    start = PLANAR_START if name.startswith("planar") else np.zeros(chain.nv)
    out = []
    while len(out) < count:
        q, qd = chain.project_consistent(
            start + 0.3 * rng.normal(size=chain.nv), rng.normal(size=chain.nv)
        )
        profile = model.rank_profile(q)
        if min(p.singular_values[p.rank - 1] / p.singular_values[0] for p in profile) < min_ratio:
            continue
        out.append((q, qd, rng.normal(size=len(chain.tree.actuated))))
    return out


def _reduced_rows(
    model: ReducedOrderModel, q: np.ndarray, qd: np.ndarray
) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """The kept constraint rows ``R_i [J_i, -X_i]`` and their ``R_i gamma_i``."""
    chain = model.closure
    g, gamma = chain.constraint_jacobian(q), chain.constraint_bias(q, qd)
    profile = model.rank_profile(q)
    bases = [profile[grasp.arm].basis for grasp in chain.grasps]
    g_r = np.vstack([b @ g[6 * i : 6 * i + 6] for i, b in enumerate(bases)])
    gamma_r = np.concatenate([b @ gamma[6 * i : 6 * i + 6] for i, b in enumerate(bases)])
    return g_r, gamma_r, bases


def _null_space(a: np.ndarray, rcond: float = 1e-10) -> np.ndarray:
    _, s, vt = np.linalg.svd(a)
    rank = int(np.sum(s > rcond * s[0])) if s.size else 0
    return vt[rank:].T


def _joint_mobility(g: np.ndarray, nv: int) -> int:
    """Dimension of the joint velocities ``qd`` with ``g [qd; V_c] = 0`` for some ``V_c``."""
    null = _null_space(g)
    return int(np.linalg.matrix_rank(null[:nv], tol=1e-9)) if null.size else 0


def _reduced_kkt(
    model: ReducedOrderModel, q: np.ndarray, qd: np.ndarray, tau: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Direct dense KKT solve of the reduced constraints (an independent check of the steps).

    Load directions with neither inertia nor a kept constraint (a massless load held by
    deficient arms) are pinned to zero acceleration, the convention of the six steps.
    """
    chain, tree, nv = model.closure, model.tree, model.nv
    g_r, gamma_r, bases = _reduced_rows(model, q, qd)
    n = nv + chain.n_load_coords
    m = np.zeros((n, n))
    m[:nv, :nv] = tree.mass_matrix(q)
    m[nv:, nv:] = chain.load_mass_matrix(q)
    f = np.concatenate(
        [tree.joint_forces(q, qd, tau) - tree.bias_forces(q, qd), -chain.load_bias_forces(q, qd)]
    )
    pinned = _null_space(np.vstack([m, g_r]))
    g_aug = np.vstack([g_r, pinned.T])
    rhs = np.concatenate([f, -gamma_r, np.zeros(pinned.shape[1])])
    kkt = np.block([[m, g_aug.T], [g_aug, np.zeros((len(g_aug), len(g_aug)))]])
    sol = np.linalg.solve(kkt, rhs)
    mu = sol[n : n + len(gamma_r)]
    wrenches, row = [], 0
    for b in bases:
        wrenches.append(b.T @ mu[row : row + len(b)])
        row += len(b)
    return sol[:nv], sol[nv:n].reshape(-1, 6), np.array(wrenches)


# --------------------------------------------------------------------------- exact cases


@pytest.mark.parametrize(("name", "ranks"), [("two_arms_box", [6, 6]), ("planar_load", [3, 3])])
def test_exact_where_no_force_is_dropped(name: str, ranks: list[int]) -> None:
    """Full-rank arms, and in-plane full-rank arms of a planar system: reduced = KKT."""
    model = _model(name)
    for q, qd, tau in _states(name, seed=3):
        assert [p.rank for p in model.rank_profile(q)] == ranks
        qdd, alpha, wrenches = model.forward_dynamics(q, qd, tau)
        qdd_k, alpha_k, wrenches_k = model.closure.forward_dynamics(q, qd, tau)
        _close(qdd, qdd_k)
        _close(alpha, alpha_k)
        _close(wrenches, wrenches_k)
        assert np.abs(model.dropped_constraint_residual(q, qd, qdd, alpha)).max() < 1e-9


def test_planar_needs_a_planar_load() -> None:
    """PLANAR_BAR's load (COM 3 cm out of plane, ixz) needs out-of-plane grasp moments.

    The arms are in-plane full rank (3, 3), so the out-of-plane rows are dropped; the
    true (KKT) wrenches have out-of-plane components there and qdd differs by O(1).
    """
    model = _model("planar_bar")
    for q, qd, tau in _states("planar_bar", seed=4, count=3):
        qdd, _, _ = model.forward_dynamics(q, qd, tau)
        qdd_k, _, wrenches_k = model.closure.forward_dynamics(q, qd, tau)
        assert np.abs(wrenches_k[:, [0, 1, 5]]).max() > 1e-2  # n_x, n_y, f_z of the grasps
        assert np.abs(qdd - qdd_k).max() > 1e-3 * np.abs(qdd_k).max()


# --------------------------------------------------------------------------- deficient cases

DEFICIENT = {
    # name: (arm ranks, joint mobility of the true closure, of the reduced closure)
    "five_bar": ([2, 3], 2, 3),
    "three_leg_platform": ([5, 5, 5], 3, 6),
    "two_arms_bar": ([4, 4], 2, 6),
}


@pytest.mark.parametrize("name", sorted(DEFICIENT))
def test_deficient_arms_change_the_mechanism(name: str) -> None:
    """Dropped rows carry real force: the reduced model is another mechanism.

    Measured over 20 states (seed 5), largest over the grasps: the KKT wrenches'
    components along dropped directions are 1.4e-3 - 2 (five-bar, left tip: its 2R arm
    cannot reach one in-plane direction, the force along its first link's joint line),
    0.1 - 1.2 (platform legs: the force along the base revolute axis), 2.3 - 320 (the
    bar's wrists); max |qdd - qdd_kkt| / max |qdd_kkt| is 6e-4 - 0.35 (median 0.11),
    6e-3 - 0.08 (0.02) and 0.13 - 4.1 (1.2). Both vanish together only where the true
    wrench happens to have no dropped component. The six steps still solve the *reduced*
    constraints exactly (dense KKT of the kept rows, 1e-9), and the dropped rows are
    violated by the reduced motion.
    """
    ranks, true_dof, reduced_dof = DEFICIENT[name]
    model = _model(name)
    chain = model.closure
    for q, qd, tau in _states(name, seed=5, count=3):
        profile = model.rank_profile(q)
        assert [p.rank for p in profile] == ranks
        assert _joint_mobility(chain.constraint_jacobian(q), model.nv) == true_dof
        assert _joint_mobility(_reduced_rows(model, q, qd)[0], model.nv) == reduced_dof

        qdd, alpha, wrenches = model.forward_dynamics(q, qd, tau)
        for got, want in zip((qdd, alpha, wrenches), _reduced_kkt(model, q, qd, tau), strict=True):
            _close(got, want)
        assert np.abs(chain.acceleration_residual(q, qd, qdd, alpha)).max() > 1e-3
        g_r, gamma_r, _ = _reduced_rows(model, q, qd)
        kept = g_r @ np.concatenate([qdd, alpha.reshape(-1)]) + gamma_r
        assert np.abs(kept).max() < 1e-9 * max(1.0, np.abs(qdd).max())

        qdd_k, _, wrenches_k = chain.forward_dynamics(q, qd, tau)
        dropped = [
            np.linalg.norm(wrenches_k[i] - profile[grasp.arm].projector @ wrenches_k[i])
            for i, grasp in enumerate(chain.grasps)
        ]
        assert max(dropped) > 1e-4
        assert np.abs(qdd - qdd_k).max() > 1e-4 * np.abs(qdd_k).max()


def test_wrenches_lie_in_the_reachable_directions() -> None:
    """Each reduced grasp wrench is ``R_i^T f_r``: no component along ``null(J_i^T)``."""
    model = _model("two_arms_bar")
    for q, qd, tau in _states("two_arms_bar", seed=6, count=2):
        profile = model.rank_profile(q)
        _, _, wrenches = model.forward_dynamics(q, qd, tau)
        for i, grasp in enumerate(model.closure.grasps):
            p = profile[grasp.arm].projector
            assert np.abs(wrenches[i] - p @ wrenches[i]).max() < 1e-9 * np.abs(wrenches[i]).max()


# --------------------------------------------------------------------------- smoothness


class _RotatedBasis(ReducedOrderModel):
    """The same model with every basis replaced by ``Q R`` (``Q`` random orthogonal)."""

    def __init__(self, name: str, seed: int) -> None:
        base = _model(name)
        super().__init__(base.tree.topology, base.tree.params, base.sv_tol)
        self._rng = np.random.default_rng(seed)

    def _arm_rank(self, a: int, jac: np.ndarray) -> ArmRank:
        out = super()._arm_rank(a, jac)
        q_mat, _ = np.linalg.qr(self._rng.normal(size=(out.rank, out.rank)))
        return ArmRank(out.arm, out.rank, out.singular_values, out.threshold, q_mat @ out.basis)


@pytest.mark.parametrize("name", ["two_arms_bar", "five_bar", "two_arms_box"])
def test_dynamics_depend_on_the_projector_only(name: str) -> None:
    """Any basis ``Q R`` of the same subspace (signs, rotations) gives the same dynamics.

    Exact in exact arithmetic; in floating point the rotated ``Lambda_r`` loses the graded
    structure of the SVD basis (``S V^T M^-1 V S``), so the agreement is only to about
    ``1e-14 (s_max / s_min)^2``. Measured: 1e-13 - 2e-12 (bar, five-bar; s_min / s_max
    ~ 0.1) and up to 1.6e-9 (box arms at s_min / s_max ~ 1.5e-3); asserted
    ``1e-13 (s_max / s_min)^2``.
    """
    model, rotated = _model(name), _RotatedBasis(name, seed=7)
    for q, qd, tau in _states(name, seed=8, count=2):
        ratio = min(
            p.singular_values[p.rank - 1] / p.singular_values[0] for p in model.rank_profile(q)
        )
        for got, want in zip(
            rotated.forward_dynamics(q, qd, tau), model.forward_dynamics(q, qd, tau), strict=True
        ):
            _close(got, want, rtol=1e-13 / ratio**2)


def _on_path(chain: ClosedChainNumeric, q: np.ndarray, index: int, value: float) -> np.ndarray:
    """Closed configuration near ``q`` with ``q[index] = value`` (min-norm Newton)."""
    q = q.copy()
    pin = np.eye(chain.nv)[index]
    for _ in range(50):
        res, d_res = chain._closure(q, jacobian=True)
        res, d_res = np.append(res, q[index] - value), np.vstack([d_res, pin])
        if np.abs(res).max() < 1e-14:
            break
        q = q - np.linalg.pinv(d_res, rcond=1e-10) @ res
    return q


def test_singular_value_crossing_jumps_the_basis_not_the_dynamics() -> None:
    """A platform leg's singular values cross; ``R`` jumps, ``R^T R`` and qdd do not.

    For leg a with spherical middle angle ``x`` (``q[3]``) the tip Jacobian's singular
    values are ``~ (1.45, 1 + c|x|, 1, 1 - c|x|, 0.32)``: two branches cross at ``x = 0``,
    so the sorted SVD swaps their (orthogonal) vectors there. This does not depend on
    LAPACK's sign conventions. Measured on a consistent path ``x = -3h .. 3h``,
    ``h = 1e-4``: ``|R(h) - R(-h)|_F ~ 2`` (>= sqrt(2) for any signs), ``|dP|_F ~ 1e-15``
    (an RPS leg's unreachable direction, the force along its fixed revolute axis, does
    not move), the reduced qdd changes by the same ~3e-3 over every step, across the
    crossing included.
    """
    model = _model("three_leg_platform")
    chain, rng = model.closure, np.random.default_rng(3)
    q, _ = chain.project_consistent(0.1 * rng.normal(size=chain.nv))
    qd0, tau = rng.normal(size=chain.nv), rng.normal(size=len(chain.tree.actuated))
    h = 1e-4
    bases, projectors, qdds = [], [], []
    for x in h * np.array([-3.0, -1.0, 1.0, 3.0]):
        q = _on_path(chain, q, 3, x)
        q, qd = chain.project_consistent(q, qd0)
        leg = model.rank_profile(q)[0]
        assert leg.rank == 5
        bases.append(leg.basis)
        projectors.append(leg.projector)
        qdds.append(model.forward_dynamics(q, qd, tau)[0])
    assert np.linalg.norm(bases[2] - bases[1]) > 1.4  # the crossing: rows swap
    assert max(np.linalg.norm(projectors[k + 1] - projectors[k]) for k in range(3)) < 1e-10
    steps = [np.abs(qdds[k + 1] - qdds[k]).max() / (2.0 * h) for k in range(3)]
    assert steps[1] < 2.0 * max(steps[0], steps[2])  # no jump across x = 0


def test_projector_and_qdd_continuous_while_numpy_basis_flips() -> None:
    """Along a path of the bar (ranks 4, 4) ``P = R^T R`` and qdd are Lipschitz in ``s``.

    Halving the step halves ``|dP|`` and ``|dqdd|`` (measured ratios 0.495 - 0.515) while
    numpy's ``R`` itself jumps: at s = 0.1 by ``|dR|_F = 2.8, 3.5`` for ``|dP|_F / ds``
    of 0.8, 0.5, and on 100 of 200 arm-steps of ``s = -0.5 .. 0.5`` (step 0.01). No
    assertion on the flips, which depend on LAPACK.
    """
    model = _model("two_arms_bar")
    chain, rng = model.closure, np.random.default_rng(5)
    direction = rng.normal(size=chain.nv)
    qd0, tau = rng.normal(size=chain.nv), rng.normal(size=len(chain.tree.actuated))

    def sample(s: float) -> tuple[list[np.ndarray], np.ndarray]:
        q, qd = chain.project_consistent(s * direction, qd0)
        return [p.projector for p in model.rank_profile(q)], model.forward_dynamics(q, qd, tau)[0]

    for s in (-0.4, 0.1, 0.5):
        p0, qdd0 = sample(s)
        p1, qdd1 = sample(s + 2e-3)
        p2, qdd2 = sample(s + 1e-3)
        for a, b, c in zip(p0, p1, p2, strict=True):
            ratio = np.linalg.norm(c - a) / np.linalg.norm(b - a)
            assert 0.4 < ratio < 0.6
        ratio = np.abs(qdd2 - qdd0).max() / np.abs(qdd1 - qdd0).max()
        assert 0.4 < ratio < 0.6


def test_rank_drop_at_a_singular_arm_makes_qdd_jump() -> None:
    """``two_arms_box`` through the left arm's elbow singularity (rank 6 -> 5 -> 6).

    The closure keeps full rank (the right arm is regular), so the KKT qdd is smooth
    through it. Measured along a consistent path ``s* + h``:

    ======  ================  =========================  =================
    |h|     s_min / s_max     |qdd_red - qdd_kkt|, rad/s^2  reduced rank
    ======  ================  =========================  =================
    1e-2    3.8e-4            1e-10                      6
    1e-4    3.8e-6            4e-9                       6
    1e-6    3.8e-8            2e-4                       6
    1e-7    3.8e-9            3e-2                       6
    <=1e-8  <= 3.8e-10        75 (|qdd| = 140)           5
    ======  ================  =========================  =================

    (``Lambda`` has condition ``(s_max / s_min)^2``; the asserted bounds are loose.)
    """
    model = _model("two_arms_box")
    chain = model.closure
    direction = np.eye(chain.nv)[2]  # left elbow

    def closed(s: float) -> np.ndarray:
        return chain.project_consistent(s * direction)[0]

    def det_left(s: float) -> float:
        jac = model.tree.tip_jacobian(closed(s))[:6, model.arm_dofs[0]]
        return float(np.linalg.det(jac))

    s_star = brentq(det_left, 0.15, 0.2, xtol=1e-15, rtol=1e-15)
    rng = np.random.default_rng(0)
    qd0, tau = rng.normal(size=chain.nv), rng.normal(size=chain.nv)
    rows = {}
    for h in (-1e-2, -1e-3, -1e-8, 0.0, 1e-8, 1e-3, 1e-2):
        q, qd = chain.project_consistent(closed(s_star + h), qd0)
        assert chain.constraint_rank(q) == 12
        left = model.rank_profile(q)[0]
        rows[h] = (
            left.rank,
            model.forward_dynamics(q, qd, tau)[0],
            chain.forward_dynamics(q, qd, tau)[0],
        )
    for h in (-1e-2, -1e-3, 1e-3, 1e-2):
        assert rows[h][0] == 6
        _close(rows[h][1], rows[h][2])
    scale = np.abs(rows[0.0][2]).max()
    for h in (-1e-8, 0.0, 1e-8):
        assert rows[h][0] == 5
        assert np.abs(rows[h][2] - rows[0.0][2]).max() < 1e-5 * scale  # KKT: continuous
        assert np.abs(rows[h][1] - rows[h][2]).max() > 0.1 * scale  # reduced: jumped


def test_only_rigid_grasps() -> None:
    """Ball and revolute grasps (3 and 5 rows) are refused, not silently welded."""
    text = (EXAMPLES / "two_arms_box.yaml").read_text(encoding="utf-8")
    text = text.replace(
        "{arm: right, position: [0, -0.15, 0]}", "{arm: right, position: [0, -0.15, 0], type: ball}"
    )
    with pytest.raises(ValueError, match="box/right: ball"):
        ReducedOrderModel(parse_topology(text, "<ball grasp>"))
