"""Numeric analysis at generation time: assemble the closure, find its rank.

The constraint rows that are independent on the constraint manifold are chosen here, at
consistent configurations found by Newton's method on the closure residual from seeded
random joint positions (deterministic). Rows that are combinations of others (planar
loops modelled in 3-D, coaxial joints) are reported with the self-stress they carry.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from soagen.numerics import damped_gauss_newton, gauss_newton

SAMPLES = 4
SAMPLE_AMPLITUDES = (0.3, 0.1, 0.03)
"""Joint offsets (rad, m) of the random starts of the assembly, tried in turn until the
loop closes unflipped; a grasp that closes flipped even from 0.03 is a user error."""
RANK_TOL = 1e-9
"""Singular values below RANK_TOL (relative to the largest entry of G) count as zero."""
WELL_POSED = 1e-5
"""Kept rows whose smallest singular value lies below this make the rank ambiguous."""
TIE = 1e-7
"""Greedy choices (rows, columns) whose norms agree to TIE (relative) are ties, broken by
topology order: a symmetric mechanism meets exact ties, and round-off (the machine's BLAS,
the assembled pose's last bits) must not decide between them."""


class ClosureError(ValueError):
    """The closure cannot be assembled, or its rank is ill-defined; ``fix`` says what to do."""

    def __init__(self, problem: str, fix: str, line: int | None = None) -> None:
        super().__init__(problem)
        self.fix, self.line = fix, line


@dataclass(frozen=True)
class RankReport:
    """Rank of the closure rows at consistent configurations, and what it means."""

    n_rows: int
    rank: int
    rows: tuple[int, ...]
    redundant: tuple[str, ...]
    self_stress: tuple[tuple[float, ...], ...]
    singular_values: tuple[float, ...]
    poses: tuple[np.ndarray, ...] = field(default=(), compare=False, repr=False)
    """The consistent configurations q the rank was found at (for later checks there)."""
    stress_pose: tuple[float, ...] = ()
    """The configuration q (rad, m; ``position_names`` order) the self-stress directions
    were found at: the first of ``poses``, to REPORTED_DIGITS (empty without a self-stress)."""


def assembler(residual: ca.Function, p: list[float]) -> Callable[[np.ndarray], np.ndarray]:
    """q0 -> joint positions near q0 with closure residual(q, p) = 0 (Gauss-Newton).

    Plain Gauss-Newton first (quadratic from a good start); where it stalls (an
    overconstrained loop such as a Bricard linkage can, far from its closed poses), the
    globalised, damped form from the same start. The residual's Jacobian is built once;
    an unassemblable closure is a ClosureError.
    """
    x = residual.mx_in(0)
    rj = ca.Function("rj", [x], [residual(x, p), ca.jacobian(residual(x, p), x)])

    def residual_and_jacobian(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, dr = rj(q)
        return r.full().ravel(), dr.full()

    def residual_only(q: np.ndarray) -> np.ndarray:
        return residual(q, p).full().ravel()

    def assemble(q0: np.ndarray) -> np.ndarray:
        q, _, worst = gauss_newton(residual_and_jacobian, q0, 1e-13, 60)
        if not worst <= 1e-9:
            q, worst = damped_gauss_newton(residual_only, residual_and_jacobian, q0, 1e-13, 100)
        if not worst <= 1e-9:
            raise ClosureError(
                "the closure could not be assembled from joint positions near zero",
                "place bases, links and grasps so that the loops close near q = 0",
            )
        return q

    return assemble


def independent_rows(G: np.ndarray, first: int = 0, tol: float = RANK_TOL) -> list[int]:
    """Rows of G that span its row space.

    Rows [0, first) are taken first, in order (pseudo-joint locks, whose torques should be
    determinate), then the others greedily by largest norm after projecting out those
    already taken.
    """
    scale = max(1.0, float(np.abs(G).max()))
    remaining = {i: G[i].astype(float) for i in range(G.shape[0])}
    chosen: list[int] = []

    def take(i: int) -> None:
        e = remaining.pop(i)
        e = e / np.linalg.norm(e)
        chosen.append(i)
        for k in remaining:
            remaining[k] = remaining[k] - (remaining[k] @ e) * e

    for i in range(first):
        if np.linalg.norm(remaining[i]) > tol * scale:
            take(i)
        else:
            remaining.pop(i)
    while remaining:
        i = first_of_largest({k: float(np.linalg.norm(v)) for k, v in remaining.items()})
        if np.linalg.norm(remaining[i]) <= tol * scale:
            break
        take(i)
    return sorted(chosen)


def first_of_largest(norms: dict[int, float]) -> int:
    """The lowest index among the entries within TIE (relative) of the largest norm."""
    top = max(norms.values())
    return min(k for k, v in norms.items() if v >= top * (1.0 - TIE))


def self_stress(G: np.ndarray, rows: list[int], r: int) -> np.ndarray:
    """The self-stress of redundant row r: s with s_r = 1 and G^T s = 0, normalised.

    Row r of G is a combination x of the independent ``rows``; s = e_r - sum x_i e_i
    (G^T s = 0: multipliers along s move no joint). Unique for a given row choice, unlike
    an SVD basis of a null space of dimension > 1.
    """
    x = np.linalg.lstsq(G[rows].T, G[r], rcond=None)[0]
    out = np.zeros(G.shape[0])
    out[r], out[rows] = 1.0, -x
    return out / np.linalg.norm(out)


REPORTED_DIGITS = 9
"""Significant digits of the poses and self-stress directions written to model.json:
round-off between machines (~1e-15) flips the last one with odds of about 1e-6."""


def _reported(value: float, scale: float = 1.0, digits: int = 6) -> float:
    """``value`` to ``digits`` significant digits, with roundoff (below 1e-9 of ``scale``) as 0.

    Keeps model.json the same when only the last bits of the assembled poses change.
    """
    return 0.0 if abs(value) < 1e-9 * scale else float(f"{value:.{digits}g}")


def closure_rank(
    assemble: Callable[[np.ndarray], np.ndarray],
    G: ca.Function,
    n_state: int,
    labels: list[str],
    p: list[float],
    first: int = 0,
    seed: int = 0,
    alignment: ca.Function | None = None,
) -> RankReport:
    """Rank and independent rows of G at SAMPLES consistent random configurations.

    G's rows [0, first) are preferred (pseudo-joint locks). ``alignment`` (cosines of the
    grasps' orientation errors) must stay positive: a loop closed with a grasp turned by
    180 degrees satisfies the residual but is the wrong mechanism.
    """
    if not labels:  # loads with one grasp each: payloads, no loop
        return RankReport(0, 0, (), (), (), ())
    rng = np.random.default_rng(seed)

    def cosines(q: np.ndarray) -> np.ndarray:
        return alignment(q, p).full().ravel() if alignment is not None else np.ones(1)

    poses = []
    for _ in range(SAMPLES):
        direction = rng.uniform(-1.0, 1.0, n_state)
        for amplitude in SAMPLE_AMPLITUDES:  # long chains can also close flipped far out
            try:
                q = assemble(amplitude * direction)
            except ClosureError:
                if amplitude == SAMPLE_AMPLITUDES[-1]:
                    raise
                continue  # from nearer the rest pose
            if cosines(q).min(initial=1.0) > 0:
                break
        else:
            raise ClosureError(
                "the loop closes only with a grasp turned by more than 90 degrees "
                f"(orientation cosines {np.round(cosines(q), 3).tolist()})",
                "check the grasps' rpy against the arms' tip frames at the rest pose",
            )
        poses.append(q)
    samples = [G(q, p).full() for q in poses]
    rows = independent_rows(samples[0], first)
    for Gq in samples[1:]:
        tol = RANK_TOL * max(1.0, float(np.abs(Gq).max()))
        if np.linalg.matrix_rank(Gq, tol=tol) != len(rows):
            raise ClosureError(
                "the closure's rank differs between consistent configurations",
                "move the mechanism's rest pose away from singular configurations",
            )
        if np.linalg.matrix_rank(Gq[rows], tol=tol) != len(rows):
            raise ClosureError(
                "the independent closure rows chosen at one configuration are dependent at another",
                "move the mechanism's rest pose away from singular configurations",
            )
    for Gq in samples:
        kept = np.linalg.svd(Gq[rows], compute_uv=False)
        if kept.min() < WELL_POSED * max(1.0, float(np.abs(Gq).max())):
            raise ClosureError(
                f"the closure is singular or nearly so at consistent configurations (smallest "
                f"singular value {kept.min():.1e} of the independent rows): the mechanism sits "
                "at a bifurcation, or two arms can only make the same kind of motion",
                "change the geometry or the axes of one arm, or the pseudo joints' axes",
            )
    s = np.linalg.svd(samples[0], compute_uv=False)
    rank = len(rows)
    redundant = [i for i in range(len(labels)) if i not in rows]
    stress = tuple(
        tuple(_reported(v, digits=REPORTED_DIGITS) for v in self_stress(samples[0], rows, r))
        for r in redundant
    )
    pose = tuple(_reported(v, digits=REPORTED_DIGITS) for v in poses[0]) if redundant else ()
    return RankReport(
        len(labels),
        rank,
        tuple(rows),
        tuple(labels[i] for i in range(len(labels)) if i not in rows),
        stress,
        tuple(_reported(v, float(s[0])) for v in s),
        tuple(poses),
        pose,
    )


@dataclass(frozen=True)
class Partition:
    """Coordinate partition of q (paper 001 (16)-(17)): S_a sorts q into [q_dep; q_ind].

    ``condition`` is cond(E_dep) at the assembled rest pose.
    """

    independent: tuple[int, ...]
    dependent: tuple[int, ...]
    condition: float


COND_LIMIT = 1e8
"""cond(E_dep) above this at the nominal configuration: the partition is unusable."""


def _column_pivots(G: np.ndarray, count: int) -> list[int]:
    """``count`` columns of G chosen greedily by largest norm after projection (QR-CP).

    Ties within TIE go to the first column in topology order (:func:`first_of_largest`).
    """
    A = G.astype(float).copy()
    chosen: list[int] = []
    for _ in range(count):
        norms = np.linalg.norm(A, axis=0)
        j = first_of_largest({k: float(v) for k, v in enumerate(norms) if k not in chosen})
        chosen.append(j)
        e = A[:, j] / np.linalg.norm(A[:, j])
        A = A - np.outer(e, e @ A)
    return chosen


def choose_partition(
    G: np.ndarray, names: tuple[str, ...], requested: tuple[str, ...] = ()
) -> Partition:
    """Independent and dependent coordinates for G qd = 0 (rows independent), (16)-(17).

    Without ``requested``: the dependent set is the best-conditioned one found by column
    pivoting. With it: checked, and a singular or ill-conditioned E_dep is reported with
    the joints to swap.
    """
    r, n = G.shape
    auto_dep = sorted(_column_pivots(G, r))
    auto_ind = [names[k] for k in range(n) if k not in auto_dep]
    if requested:
        if len(requested) != n - r:
            raise ClosureError(
                f"the closed chain has {n - r} independent DOF, but {len(requested)} "
                "independent coordinates are listed",
                f"list {n - r}, e.g. independent: [{', '.join(auto_ind)}]",
            )
        ind = [names.index(name) for name in requested]
        dep = [k for k in range(n) if k not in ind]
    else:
        dep, ind = auto_dep, [k for k in range(n) if k not in auto_dep]
    E_dep = G[:, dep]
    cond = float(np.linalg.cond(E_dep)) if r else 1.0
    if cond > COND_LIMIT:
        stuck = [names[dep[k]] for k in np.argsort(np.linalg.svd(E_dep)[2][-1] ** 2)[::-1][:1]]
        raise ClosureError(
            f"E_dep is singular (condition {cond:.1e}) with independent coordinates "
            f"{', '.join(names[k] for k in ind)}: {stuck[0]} cannot be dependent there",
            f"swap it into the independent set, e.g. independent: [{', '.join(auto_ind)}]",
        )
    return Partition(tuple(ind), tuple(dep), cond)


def check_mass_matrix(
    M: ca.Function,
    n_state: int,
    names: tuple[str, ...],
    p: list[float],
    lines: tuple[int | None, ...] = (),
    seed: int = 1,
) -> None:
    """The tree's mass matrix must be positive definite: no joint may move no inertia.

    Checked at 3 random configurations; a (near) zero eigenvalue names the joint whose
    coordinate dominates its eigenvector (e.g. a point mass on a revolute axis).
    """
    if not names:
        raise ClosureError(
            "the model has no degrees of freedom: every joint is fixed",
            "make at least one joint revolute, prismatic or spherical",
        )
    rng = np.random.default_rng(seed)
    for _ in range(3):
        w, v = np.linalg.eigh(M(rng.uniform(-1.0, 1.0, n_state), p).full())
        if w[0] <= 1e-10 * max(1.0, float(w[-1])):
            k = int(np.argmax(np.abs(v[:, 0])))
            raise ClosureError(
                f"the mass matrix is singular: coordinate {names[k]!r} moves no inertia "
                f"(smallest eigenvalue {w[0]:.1e})",
                "give the links it moves mass and a rotational inertia about its axis, "
                "or make the joint fixed",
                lines[k] if lines else None,
            )
