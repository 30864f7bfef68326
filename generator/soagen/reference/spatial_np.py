"""Small numpy helpers of 3D rotations and 6D spatial (Plücker) algebra, used by the reference.

The conventions of :mod:`soagen.reference.numeric`: spatial motion vectors are
``[omega; v]`` (rad/s; m/s of the point at the frame origin), spatial force vectors
``[n; f]`` (N m about the frame origin; N), both in the axes of the frame they are
expressed in. ``X = plucker(E, r)`` maps motion vectors from frame A to frame B, where
``E`` rotates A coordinates into B coordinates and ``r`` is B's origin relative to A's
origin in A coordinates (m); ``X.T`` maps force vectors from B to A. Angles in rad, rpy
means ``Rz(yaw) Ry(pitch) Rx(roll)``. The SO(3) helpers (:func:`so3_log`,
:func:`right_jacobian_inverse`) and the twist transport :func:`transport` (world axes,
``[omega; v]`` moved to a displaced reference point) serve the closed-chain reference.
numpy and ``math`` only: nothing here is shared with the symbolic
:mod:`soagen.dynamics.spatial`.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "UNIT",
    "crf",
    "crm",
    "plucker",
    "right_jacobian_inverse",
    "rot_axis",
    "rpy_matrix",
    "skew",
    "so3_log",
    "spatial_inertia",
    "transport",
]

UNIT: dict[str, np.ndarray] = {c: np.eye(3)[i] for i, c in enumerate("xyz")}
"""The unit vectors ``x``, ``y``, ``z`` by name (joint axes and rotation sequences)."""


# --------------------------------------------------------------------------- 3D / 6D helpers


def skew(w: np.ndarray) -> np.ndarray:
    """Cross-product matrix: ``skew(w) @ u == np.cross(w, u)``."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rot_axis(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` (rad) about the unit vector ``axis`` (Rodrigues)."""
    k = skew(np.asarray(axis, dtype=float))
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    return rot_axis(UNIT["z"], yaw) @ rot_axis(UNIT["y"], pitch) @ rot_axis(UNIT["x"], roll)


def plucker(e: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Motion transform from frame A to B: ``[[E, 0], [-E skew(r), E]]`` (see module doc)."""
    x = np.zeros((6, 6))
    x[:3, :3] = e
    x[3:, 3:] = e
    x[3:, :3] = -e @ skew(r)
    return x


def crm(v: np.ndarray) -> np.ndarray:
    """Spatial cross product for motion vectors: ``crm(v) @ m == v x m``."""
    out = np.zeros((6, 6))
    out[:3, :3] = skew(v[:3])
    out[3:, 3:] = skew(v[:3])
    out[3:, :3] = skew(v[3:])
    return out


def crf(v: np.ndarray) -> np.ndarray:
    """Spatial cross product for force vectors: ``crf(v) @ f == v x* f``."""
    return -crm(v).T


def spatial_inertia(mass: float, com: np.ndarray, inertia_com: np.ndarray) -> np.ndarray:
    """6x6 inertia about the frame origin from mass (kg), COM (m) and COM inertia (kg m^2)."""
    c = skew(com)
    out = np.zeros((6, 6))
    out[:3, :3] = inertia_com + mass * (c @ c.T)
    out[:3, 3:] = mass * c
    out[3:, :3] = mass * c.T
    out[3:, 3:] = mass * np.eye(3)
    return out


# --------------------------------------------------------------------------- SO(3) helpers


def so3_log(r: np.ndarray) -> np.ndarray:
    """Rotation vector ``phi`` (rad) with ``expm(skew(phi)) == r``, for any angle in [0, pi]."""
    w = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])  # sin(t) a
    cos = min(1.0, max(-1.0, 0.5 * (float(np.trace(r)) - 1.0)))
    sin = float(np.linalg.norm(w))
    theta = math.atan2(sin, cos)
    if cos > -0.9:  # sin(theta) is well away from zero unless theta ~ 0, where theta/sin -> 1
        return w if sin < 1e-300 else (theta / sin) * w
    # near pi: the axis from the symmetric part (R + R^T)/2 = cos 1 + (1 - cos) a a^T
    outer = (0.5 * (r + r.T) - cos * np.eye(3)) / (1.0 - cos)
    k = int(np.argmax(np.diag(outer)))
    axis = outer[:, k] / math.sqrt(outer[k, k])
    if axis @ w < 0.0:
        axis = -axis
    return theta * axis


def right_jacobian_inverse(phi: np.ndarray) -> np.ndarray:
    """``J_r^-1(phi)``: ``log(R exp(skew(e))) = phi + J_r^-1(phi) e + O(e^2)``."""
    theta = float(np.linalg.norm(phi))
    k = skew(phi)
    if theta < 1e-4:
        coeff = 1.0 / 12.0 + theta**2 / 720.0
    else:
        coeff = 1.0 / theta**2 - (1.0 + math.cos(theta)) / (2.0 * theta * math.sin(theta))
    return np.eye(3) + 0.5 * k + coeff * (k @ k)


def transport(r: np.ndarray) -> np.ndarray:
    """Twist transport ``[[1, 0], [-skew(r), 1]]`` to a point displaced by ``r`` (m)."""
    x = np.eye(6)
    x[3:, :3] = -skew(r)
    return x
