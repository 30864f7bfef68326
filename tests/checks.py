"""NaN-safe comparisons for the tests: a non-finite value on either side is a failure.

Python's ``max`` keeps its first argument when compared with NaN (``max(0.0, nan)`` is
0.0), so ``worst = max(worst, err)`` silently passes a model that returns NaN. Every
aggregation here returns ``inf`` instead, which fails any tolerance.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np


def rel_err(actual: object, expected: object) -> float:
    """``max |actual - expected| / max(1, max |expected|)``; inf on any non-finite entry.

    Also inf when the shapes differ. Empty arrays compare equal (0).
    """
    a, e = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    if a.shape != e.shape or not (np.isfinite(a).all() and np.isfinite(e).all()):
        return math.inf
    if not e.size:
        return 0.0
    return float(np.abs(a - e).max()) / max(1.0, float(np.abs(e).max()))


def worst(errors: Iterable[float]) -> float:
    """The largest of ``errors`` (0 if none); inf if any is NaN or inf."""
    out = 0.0
    for err in errors:
        if not math.isfinite(err):
            return math.inf
        out = max(out, err)
    return out


def worst_rel(pairs: Iterable[tuple[object, object]]) -> float:
    """:func:`worst` of :func:`rel_err` over ``(actual, expected)`` pairs."""
    return worst(rel_err(a, b) for a, b in pairs)


def spread(values: Iterable[float]) -> float:
    """``max - min`` of ``values``; inf if any is non-finite (or there are none)."""
    v = np.asarray(list(values), dtype=float)
    if not v.size or not np.isfinite(v).all():
        return math.inf
    return float(v.max() - v.min())


def largest(values: Iterable[float]) -> float:
    """``max`` of ``values``; inf if any is non-finite (or there are none)."""
    v = np.asarray(list(values), dtype=float)
    if not v.size or not np.isfinite(v).all():
        return math.inf
    return float(v.max())


def assert_close(
    actual: object,
    expected: object,
    tol: float,
    what: str = "",
    indeterminate: object | None = None,
) -> float:
    """Assert ``rel_err(actual, expected) <= tol``; returns the error reached.

    ``indeterminate`` (boolean mask of ``actual``'s shape): entries named indeterminate on
    purpose; exactly those must be NaN in ``actual``, and they are not compared.
    """
    a, e = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    assert a.shape == e.shape, f"{what}: shape {a.shape} != expected {e.shape}"
    if indeterminate is not None:
        mask = np.asarray(indeterminate, dtype=bool)
        assert np.array_equal(np.isnan(a), mask), (
            f"{what}: NaN at {np.argwhere(np.isnan(a)).tolist()}, "
            f"named indeterminate {np.argwhere(mask).tolist()}"
        )
        a, e = a[~mask], e[~mask]
    err = rel_err(a, e)
    assert err <= tol, f"{what}: relative error {err:.3e} > {tol:.1e}"
    return err


def energy_drift(energies: Iterable[float], kinetic: Iterable[float] = ()) -> float:
    """``max |E - E_0| / (|E_0| + max kinetic)``; inf if any value is non-finite."""
    e = np.asarray(list(energies), dtype=float)
    k = np.asarray(list(kinetic), dtype=float)
    if not e.size or not (np.isfinite(e).all() and np.isfinite(k).all()):
        return math.inf
    scale = abs(float(e[0])) + (float(k.max()) if k.size else 0.0)
    return float(np.abs(e - e[0]).max()) / scale
