"""The cases of a study: the variables' values, case by case, and each case's content key.

Grids are every combination (the first variable slowest); random samples are uniform in
each range; Latin hypercube samples put one case in each of N equal strata of every
variable (McKay, Beckman and Conover 1979). Both draw from numpy's PCG64 seeded by the
study, so the same study gives the same cases on every machine and every run.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass

import numpy as np

from soagen.sweep.study import Study


@dataclass(frozen=True)
class Case:
    """One run of a study: its index (0, 1, ...), the variables' values, its content key."""

    index: int
    values: dict[str, float]
    key: str
    """sha256 (hex, 16 digits) of the model, the base scenario, the study's settings and
    metrics, and the values: equal keys mean the same run with the same result."""


def sample(study: Study) -> list[dict[str, float]]:
    """The values of every case, in case order."""
    names = [v.name for v in study.variables]
    s = study.sampling
    if s.method == "grid":
        return [
            dict(zip(names, combo, strict=True))
            for combo in itertools.product(*(v.grid() for v in study.variables))
        ]
    rng = np.random.Generator(np.random.PCG64(s.seed))
    n, d = s.count, len(names)
    if s.method == "random":
        unit = rng.random((n, d))
    else:  # latin_hypercube: one point per stratum [k/n, (k+1)/n) of every variable
        unit = np.empty((n, d))
        for j in range(d):
            unit[:, j] = (rng.permutation(n) + rng.random(n)) / n
    low = np.array([v.low for v in study.variables], dtype=float)
    high = np.array([v.high for v in study.variables], dtype=float)
    points = low + unit * (high - low)
    return [dict(zip(names, (float(x) for x in row), strict=True)) for row in points]


def case_key(context: str, values: dict[str, float]) -> str:
    """The content key of a case: sha256 over its context and its exact values."""
    text = json.dumps([context, sorted((k, v.hex()) for k, v in values.items())])
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def make_cases(study: Study, context: str) -> list[Case]:
    """Every case of ``study``; ``context`` identifies the model and base scenario (hashed)."""
    full = context + "\n" + study.definition()
    return [Case(k, values, case_key(full, values)) for k, values in enumerate(sample(study))]
