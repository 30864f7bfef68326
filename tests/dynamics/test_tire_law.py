"""The Magic Formula tire law (soagen.dynamics.tire_law) against the formula itself.

The law's force at a steady deflection d (d_dot = 0) must be the spec's simplified Magic
Formula F = D sin(C atan(B s)), D = mu N, B = K / (C D), of the transient slip
s = d / sigma, sigma = K / k, evaluated here directly with math (not through the law):
force-slip curves at several loads, F = k d for small d, the peak mu N, saturation,
combined slip never beyond mu N, no force at N = 0, and smoothness (the derivative
continuous: finite differences on both sides of every point of a fine grid, through
u = 0 and through the load floor). The numpy reference's own implementation
(soagen.reference.tire_law) agrees with the symbolic one at random inputs.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from soagen.dynamics.algebra import CasadiSX, SymPy
from soagen.dynamics.tire_law import load_floor, magic_formula
from soagen.reference import tire_law as reference
from tests.checks import rel_err, worst

MU, C_X, C_Y, K_X, K_Y, K = 0.9, 1.65, 1.3, 30.0, 12.0, 150000.0
N_0 = 100.0


def _law() -> ca.Function:
    """(f_t, f_n, N, mu, C_x, C_y, N_0) -> (F_t, F_n) of the symbolic law, CasADi SX."""
    alg = CasadiSX()
    f_t, f_n, N, mu, cx, cy, n0 = (ca.SX.sym(s) for s in ("ft", "fn", "N", "mu", "cx", "cy", "n0"))
    N_f = load_floor(alg, N, n0)
    F_t, F_n = magic_formula(alg, (f_t, f_n), N, N_f, mu, (cx, cy))
    return ca.Function("law", [f_t, f_n, N, mu, cx, cy, n0], [F_t, F_n])


LAW = _law()


def force(f_t: float, f_n: float, N: float, C: tuple[float, float] = (C_X, C_Y)) -> np.ndarray:
    F_t, F_n = LAW(f_t, f_n, N, MU, C[0], C[1], N_0)
    return np.array([float(F_t), float(F_n)])


def pacejka(s: float, N: float, C: float, K_per_N: float) -> float:
    """The spec's formula, directly: D sin(C atan(B s)), D = mu N, B = K / (C D)."""
    D = MU * N
    B = K_per_N * N / (C * D)
    return D * math.sin(C * math.atan(B * s))


@pytest.mark.parametrize("N", [300.0, 1500.0, 3000.0, 6000.0])
def test_pure_slip_curves_are_the_magic_formula(N: float) -> None:
    """Steady deflection d: F(k d) = D sin(C atan(B d / sigma)) in each direction (1e-12)."""
    errors = []
    for direction, (C, K_per_N) in enumerate(((C_X, K_X), (C_Y, K_Y))):
        sigma = K_per_N * N / K
        for s in np.concatenate([-np.geomspace(1e-5, 3, 40), np.geomspace(1e-5, 3, 40)]):
            d = s * sigma
            f = [0.0, 0.0]
            f[direction] = K * d
            got = force(*f, N)
            errors.append(rel_err(got[direction], pacejka(s, N, C, K_per_N)))
            assert got[1 - direction] == 0.0
    assert worst(errors) < 1e-12, worst(errors)


def test_small_deflections_give_the_spring_and_the_peak_is_mu_n() -> None:
    """F = k d (+ c d_dot: any linear force) to O(u^2); max over slip = mu N at B s = tan(pi/2C)."""
    N = 3000.0
    for direction, C in enumerate((C_X, C_Y)):
        f = [0.0, 0.0]
        f[direction] = 1e-3 * MU * N  # u = 1e-3 / C
        small = force(*f, N)[direction]
        assert abs(small / f[direction] - 1.0) < 1e-6
        u_peak = math.tan(math.pi / (2 * C))
        f[direction] = u_peak * C * MU * N
        peak = force(*f, N)[direction]
        assert abs(peak - MU * N) < 1e-9 * MU * N
        nearby = [force(*[v if i == direction else 0.0 for i in range(2)], N)[direction]
                  for v in np.linspace(0.5, 1.5, 41) * f[direction]]  # fmt: skip
        assert max(nearby) <= peak * (1 + 1e-12)
        f[direction] = 1e6 * C * MU * N  # saturation: sin(C pi / 2) of D far out
        assert abs(force(*f, N)[direction] / (MU * N) - math.sin(C * math.pi / 2)) < 1e-5


def test_combined_slip_never_exceeds_mu_n_and_lift_off_gives_nothing() -> None:
    """|F| <= mu N at 2000 random (f, N); F = 0 at N = 0; sign of F that of f (dissipative)."""
    rng = np.random.default_rng(7)
    for _ in range(2000):
        N = rng.uniform(0.0, 8000.0)
        f = rng.normal(size=2) * 10 ** rng.uniform(-2, 5)
        F = force(*f, N)
        assert math.hypot(*F) <= MU * N * (1 + 1e-12) + 1e-300
        assert np.all(F * f >= 0.0)
    assert np.all(force(500.0, -800.0, 0.0) == 0.0)
    assert np.all(np.isfinite(force(0.0, 0.0, 0.0)))


def test_the_law_is_smooth() -> None:
    """One-sided finite-difference slopes agree on both sides of every grid point (C^1).

    Through u = 0 (both directions' signs change), along the combined-slip circle and
    through the load floor N = N_0 (the C^1 join): the left and right slopes differ by
    O(h) only; a kink (e.g. |u| without regularisation of the floor) would leave a jump.
    """
    h = 1e-6
    N = 2000.0
    for direction in range(2):
        for f0 in np.linspace(-3 * MU * N, 3 * MU * N, 61):
            f = np.array([0.3 * MU * N, 0.0]) if direction else np.array([0.0, -0.2 * MU * N])
            f[direction] = f0
            step = np.zeros(2)
            step[direction] = h * MU * N
            right = (force(*(f + step), N) - force(*f, N)) / h
            left = (force(*f, N) - force(*(f - step), N)) / h
            assert np.abs(right - left).max() < 1e-3 * MU * N, (f0, right, left)
    for f_t in (100.0, 2000.0):
        dN = 1e-4
        right = (force(f_t, 50.0, N_0 + dN) - force(f_t, 50.0, N_0)) / dN
        left = (force(f_t, 50.0, N_0) - force(f_t, 50.0, N_0 - dN)) / dN
        assert np.abs(right - left).max() < 1e-2 * np.abs(right).max()


def test_the_reference_implements_the_same_law() -> None:
    """soagen.reference.tire_law.combined and floored agree with the symbolic law (1e-13)."""
    rng = np.random.default_rng(11)
    errors = []
    for _ in range(500):
        N = rng.uniform(0.0, 3 * N_0) if rng.uniform() < 0.5 else rng.uniform(0, 8000)
        f = rng.normal(size=2) * 10 ** rng.uniform(-3, 5)
        C = rng.uniform(0.5, 2.0, 2)
        F = force(*f, N, (C[0], C[1]))
        N_f = reference.floored(N, N_0)
        errors.append(rel_err(F, reference.combined(f, N, N_f, MU, C)))
    assert worst(errors) < 1e-13, worst(errors)


def test_sympy_and_casadi_give_the_same_law() -> None:
    """The law over the SymPy back end (exact) matches CasADi's at a few points."""
    import sympy as sp

    alg = SymPy()
    f_t, f_n, N = sp.symbols("f_t f_n N", real=True)
    N_f = load_floor(alg, N, alg.constant(N_0))
    F = magic_formula(
        alg, (f_t, f_n), N, N_f, alg.constant(MU), (sp.Rational(33, 20), sp.Rational(13, 10))
    )
    for point in ((1000.0, -300.0, 2500.0), (5.0, 2.0, 40.0), (-8000.0, 9000.0, 3000.0)):
        values = dict(zip((f_t, f_n, N), point, strict=True))
        got = np.array([float(F_i.subs(values).evalf(30)) for F_i in F])
        assert rel_err(got, force(*point)) < 1e-13
