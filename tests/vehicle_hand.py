"""Hand estimates of a four-wheel vehicle's natural frequencies (quarter- and half-car models).

Shared by the paper's vehicle and the wishbone vehicle tests: only the masses and the
unsprung corner's effective mass differ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Vehicle:
    """What the hand models need (SI units; rates at the wheel, the tire's in series)."""

    sprung: float
    """Sprung mass (kg) and its roll and pitch inertias (kg m^2) about its centre of mass."""
    Ixx: float
    Iyy: float
    h: float
    """Height of the sprung centre of mass above the roll centre, on the ground (m)."""
    a: float
    b: float
    track: float
    k_front: float
    k_rear: float
    k_tire_z: float
    k_tire_xy: float
    m_hop: float
    """Effective mass of a corner in wheel hop (kg), the chassis held."""
    g: float = 9.81


def hand_frequencies(v: Vehicle) -> dict[str, float]:
    """Natural frequencies (Hz): bounce, pitch, roll, sway, hop front, hop rear.

    Bounce and pitch: the sprung mass on four corners, each the suspension and tire rates
    in series (2 x 2 eigenproblem in heave and pitch). Roll and sway: the sprung mass on the
    series rates (roll stiffness 2 (t/2)^2 (k_f + k_r), less m g h) and on the lateral tire
    springs at the ground (2 x 2 in lateral sway and roll). Wheel hop: the corner's
    effective mass on the suspension + tire rates.
    """
    kf = v.k_front * v.k_tire_z / (v.k_front + v.k_tire_z)
    kr = v.k_rear * v.k_tire_z / (v.k_rear + v.k_tire_z)
    K = np.array([[2 * (kf + kr), 2 * (kr * v.b - kf * v.a)],
                  [2 * (kr * v.b - kf * v.a), 2 * (kf * v.a**2 + kr * v.b**2)]])  # fmt: skip
    bounce, pitch = np.sqrt(np.linalg.eigvals(np.linalg.solve(np.diag([v.sprung, v.Iyy]), K)))
    m, h = v.sprung, v.h
    K_roll = np.diag([4 * v.k_tire_xy, 2 * (v.track / 2) ** 2 * (kf + kr) - m * v.g * h])
    M_roll = np.array([[m, -m * h], [-m * h, v.Ixx + m * h**2]])
    roll = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(M_roll, K_roll)).real))
    hz = {
        "bounce": min(bounce, pitch),
        "pitch": max(bounce, pitch),
        "roll": roll[0],
        "sway": roll[1],
        "hop front": np.sqrt((v.k_front + v.k_tire_z) / v.m_hop),
        "hop rear": np.sqrt((v.k_rear + v.k_tire_z) / v.m_hop),
    }
    return {k: float(x) / (2 * np.pi) for k, x in hz.items()}
