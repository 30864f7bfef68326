"""Small shared numerics: Gauss-Newton for closure residuals and the classical RK4 step.

The lowest module of the package: numpy only, no soagen import. Both the generation-time
analysis, the runtime and the independent numerical reference use it; none of them may
share more than this generic arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

RANK_RCOND = 1e-10
"""Singular values below this (relative) count as zero in the Gauss-Newton least squares.

A redundant closure (self-stress) has an exactly singular G whose zero singular value
comes out at ~1e-15 in floating point: numpy's default cut (eps * size) can keep it and
divide roundoff by it (seen on the two-wheeled cart: a 0.46 rad/s jump in one step).
"""

Residual = Callable[[np.ndarray], np.ndarray]
ResidualAndJacobian = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
StepSolver = Callable[[np.ndarray, np.ndarray], np.ndarray]


def minimum_norm_step(jacobian: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The least-squares solution of J dq = r of least norm (cut-off RANK_RCOND)."""
    return np.linalg.lstsq(jacobian, r.ravel(), rcond=RANK_RCOND)[0]


def gauss_newton(
    residual_and_jacobian: ResidualAndJacobian,
    q0: np.ndarray,
    tol: float,
    iters: int,
) -> tuple[np.ndarray, float, float]:
    """Q near q0 with r(q) = 0 by minimum-norm Gauss-Newton steps (undamped).

    Returns (q, sum of the largest step entries, final max |r|); stops at max |r| <= tol.
    """
    q, moved = np.array(q0, dtype=float), 0.0
    for _ in range(iters):
        r, dr = residual_and_jacobian(q)
        if not r.size or np.abs(r).max() <= tol:
            return q, moved, float(np.abs(r).max(initial=0.0))
        step = minimum_norm_step(dr, r)
        q -= step
        moved += float(np.abs(step).max())
    return q, moved, float(np.abs(residual_and_jacobian(q)[0]).max(initial=0.0))


def damped_gauss_newton(
    residual: Residual,
    residual_and_jacobian: ResidualAndJacobian,
    q0: np.ndarray,
    tol: float,
    max_iter: int,
    step_of: StepSolver = minimum_norm_step,
) -> tuple[np.ndarray, float]:
    """(q, max |r|) after at most ``max_iter`` globalised Gauss-Newton steps from ``q0``.

    The minimum-norm step ``step_of(J, r)`` with a backtracking line search on |r|^2
    (Armijo, halving 10 times); where no length decreases it, Levenberg-Marquardt steps
    (J^T J + mu I) dq = J^T r with a growing damping mu. Near a root the full step is
    taken, so convergence stays quadratic, also for rank-deficient (overconstrained)
    residuals. A local minimum of |r|^2 that is not a root ends the iteration early.
    """
    q = np.array(q0, dtype=float)
    res, d_res = residual_and_jacobian(q)
    if res.size == 0:
        return q, 0.0
    mu = 0.0
    for _ in range(max_iter):
        worst = float(np.max(np.abs(res)))
        if not math.isfinite(worst) or worst <= tol:
            return q, worst
        cost = float(res @ res)
        step = -step_of(d_res, res)
        taken = False
        for length in 0.5 ** np.arange(11):
            trial = q + length * step
            r_trial = residual(trial)
            if float(r_trial @ r_trial) < (1.0 - 1e-4 * length) * cost:
                q, taken = trial, True
                break
        if not taken:  # Levenberg-Marquardt: shorter steps towards steepest descent
            jtj, g = d_res.T @ d_res, d_res.T @ res
            mu = max(10.0 * mu, 1e-6 * float(np.trace(jtj)) / max(1, q.size))
            for _ in range(12):
                trial = q - np.linalg.solve(jtj + mu * np.eye(q.size), g)
                r_trial = residual(trial)
                if float(r_trial @ r_trial) < cost:
                    q, taken = trial, True
                    break
                mu *= 10.0
            if not taken:  # a local minimum of |r|^2 that is not a root
                return q, worst
        else:
            mu = 0.0
        res, d_res = residual_and_jacobian(q)
    return q, float(np.max(np.abs(res)))


def rk4(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, h: float) -> np.ndarray:
    """One classical Runge-Kutta step of the autonomous x' = f(x) with step h."""
    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
