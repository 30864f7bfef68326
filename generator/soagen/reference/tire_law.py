"""The numpy reference's tire law: Magic Formula slip with relaxation (numbers, not symbols).

Written from docs/topology.md ("Tire laws"), not from :mod:`soagen.dynamics` (a contract
forbids the import). A slip-tired contact's two horizontal tire springs (coordinates
``q_h``, horizontal unit axes the columns of ``A``, rate k, damping c) hold the wheel's
material contact point ``P' = G + A q_h`` to the contact patch ``G`` on the ground. With
the heading frame ``E = [t n]`` (``t = (cos psi, sin psi)``, ``n = (-sin psi, cos psi)``)
and the tire's normal force ``N``:

* ``N_f = N`` for ``N >= N_0``, else ``N_0/2 + N^2/(2 N_0)``;
* ``e = E^T A q_h`` the deflection in the heading frame, ``slip = k e / (K N_f)`` per
  direction (``K = (K_x, K_y)``: the transient slips d / sigma, sigma = K N_f / k);
* ``V_x = t . (P_roll + A qd_h)``, ``w = sqrt(V_x^2 + v_0^2)``, the patch slides at
  ``v_slide = w E slip`` (world) and the deflection changes at ``e_dot = E^T (A qd_h) -
  w slip``;
* ``f = k e + c e_dot``, ``u = f / (C mu N_f)`` per direction, ``|u|`` regularised by
  1e-9, ``F = mu N sin(C atan|u|) u / |u|`` (the element's pull on the patch, heading
  frame); the wheel gets ``-E F`` (world), i.e. ``-A^T E F`` on the springs' coordinates;
* ``P_slide = (E F) . v_slide``, ``P_deflection = (E F) . E e_dot`` (W).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

REGULAR = 1e-9
"""The combined slip magnitude is sqrt(u_x^2 + u_y^2 + REGULAR^2)."""


@dataclass(frozen=True)
class SlipLaw:
    """A slip-tired contact's law at fixed parameter values (floats; SI units)."""

    springs: tuple[int, int]  # dof indices of the two horizontal tire springs
    axes: np.ndarray  # (2, 2): their horizontal unit axes as columns (world x, y)
    k: float  # spring rate (N/m)
    c: float  # damping (N s/m)
    mu: float
    C: np.ndarray  # (2,): C_x, C_y
    K: np.ndarray  # (2,): slip stiffness per unit load, longitudinal and lateral
    load_floor: float  # N_0 (N)
    speed_floor: float  # v_0 (m/s)


@dataclass(frozen=True)
class TireState:
    """The law evaluated at one state: heading-frame force and slip, world slide."""

    force: np.ndarray  # (2,) ground force on the wheel, [longitudinal, lateral] (N)
    slip: np.ndarray  # (2,) [kappa', alpha']
    slide: np.ndarray  # (2,) patch sliding velocity, world x, y (m/s)
    generalized: np.ndarray  # (2,) force on the two spring coordinates (N)
    P_slide: float  # W
    P_deflection: float  # W


def floored(N: float, floor: float) -> float:
    """The load floor: ``N`` above ``floor``, ``floor/2 + N^2/(2 floor)`` below (N)."""
    return N if N >= floor else 0.5 * floor + N * N / (2.0 * floor)


def combined(f: np.ndarray, N: float, N_f: float, mu: float, C: np.ndarray) -> np.ndarray:
    """Magic Formula of the linear force ``f`` (2,), both directions at |u| (N)."""
    u = f / (C * mu * N_f)
    size = math.sqrt(float(u @ u) + REGULAR**2)
    return mu * N * np.sin(C * math.atan(size)) * u / size


def evaluate(
    law: SlipLaw, psi: float, q_h: np.ndarray, qd_h: np.ndarray, p_roll: np.ndarray, N: float
) -> TireState:
    """The law (module doc) at heading ``psi``, spring coordinates and rates, normal ``N``."""
    E = np.array([[math.cos(psi), -math.sin(psi)], [math.sin(psi), math.cos(psi)]])
    N_f = floored(N, law.load_floor)
    e = E.T @ (law.axes @ q_h)
    v_point = law.axes @ qd_h
    slip = law.k * e / (law.K * N_f)
    w = math.hypot(float(E[:, 0] @ (p_roll + v_point)), law.speed_floor)
    slide = w * (E @ slip)
    e_dot = E.T @ v_point - w * slip
    pull = combined(law.k * e + law.c * e_dot, N, N_f, law.mu, law.C)
    pull_world = E @ pull
    return TireState(
        force=-pull,
        slip=slip,
        slide=slide,
        generalized=-(law.axes.T @ pull_world),
        P_slide=float(pull_world @ slide),
        P_deflection=float(pull_world @ (E @ e_dot)),
    )
