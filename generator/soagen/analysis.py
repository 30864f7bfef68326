"""Numeric analysis at generation time: assemble the closure, find its rank.

The constraint rows that are independent on the constraint manifold are chosen here, at
consistent configurations found by Newton's method on the closure residual from seeded
random joint positions (deterministic). Rows that are combinations of others (planar
loops modelled in 3-D, coaxial joints) are reported with the self-stress they carry.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

SAMPLES = 4
RANK_TOL = 1e-9
"""Singular values below RANK_TOL (relative to the largest entry of G) count as zero."""
WELL_POSED = 1e-5
"""Kept rows whose smallest singular value lies below this make the rank ambiguous."""


class ClosureError(ValueError):
    """The closure cannot be assembled, or its rank is ill-defined; ``fix`` says what to do."""

    def __init__(self, problem: str, fix: str) -> None:
        super().__init__(problem)
        self.fix = fix


@dataclass(frozen=True)
class RankReport:
    """Rank of the closure rows at consistent configurations, and what it means."""

    n_rows: int
    rank: int
    rows: tuple[int, ...]
    redundant: tuple[str, ...]
    self_stress: tuple[tuple[float, ...], ...]
    singular_values: tuple[float, ...]


def assemble(residual: ca.Function, q0: np.ndarray, p: list[float], iters: int = 60) -> np.ndarray:
    """Joint positions near q0 with closure residual(q) = 0: Gauss-Newton (minimum-norm steps)."""
    x, par = residual.mx_in(0), residual.mx_in(1)
    jac = ca.Function("dr", [x, par], [ca.jacobian(residual(x, par), x)])
    q = np.array(q0, dtype=float)
    for _ in range(iters):
        r = residual(q, p).full().ravel()
        if np.abs(r).max() < 1e-13:
            return q
        q = q - np.linalg.lstsq(jac(q, p).full(), r, rcond=None)[0]
    if np.abs(residual(q, p).full()).max() > 1e-9:
        raise ClosureError(
            "the closure could not be assembled from joint positions near zero",
            "place bases, links and grasps so that the loops close near q = 0",
        )
    return q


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
        i = max(remaining, key=lambda k: np.linalg.norm(remaining[k]))
        if np.linalg.norm(remaining[i]) <= tol * scale:
            break
        take(i)
    return sorted(chosen)


def closure_rank(
    residual: ca.Function,
    G: ca.Function,
    n_state: int,
    labels: list[str],
    p: list[float],
    first: int = 0,
    seed: int = 0,
) -> RankReport:
    """Rank and independent rows of G at SAMPLES consistent random configurations.

    G's rows [0, first) are preferred (pseudo-joint locks).
    """
    rng = np.random.default_rng(seed)
    samples = [
        G(assemble(residual, rng.uniform(-0.3, 0.3, n_state), p), p).full() for _ in range(SAMPLES)
    ]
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
                "the independent closure rows chosen at one configuration are dependent at another"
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
    u, s, _ = np.linalg.svd(samples[0])
    rank = len(rows)
    stress = tuple(tuple(float(f"{v:.6g}") for v in u[:, k]) for k in range(rank, len(labels)))
    return RankReport(
        len(labels),
        rank,
        tuple(rows),
        tuple(labels[i] for i in range(len(labels)) if i not in rows),
        stress,
        tuple(float(f"{v:.6g}") for v in s),
    )
