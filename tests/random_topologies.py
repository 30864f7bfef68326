"""Random valid topology files and random states, for reference comparisons.

``random_topology_yaml(seed)`` writes YAML text exercising every feature of the format:
several arms, every joint type, oblique unit axes, offsets and rpy, COM offsets, full
inertia tensors (random rotations of random principal moments that obey the triangle
inequality), base and tip placements, springs, dampers, actuated flags and parameters
used in expressions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import yaml

from soagen.model.topology import Topology

JOINT_KINDS: tuple[str, ...] = ("revolute", "prismatic", "spherical", "fixed")
SEQUENCES: tuple[str, ...] = tuple(
    a + b + c for a in "xyz" for b in "xyz" for c in "xyz" if a != b and b != c
)


def _vec(rng: np.random.Generator, scale: float) -> list[float]:
    return [float(v) for v in rng.uniform(-scale, scale, 3)]


def _unit(rng: np.random.Generator) -> list[float]:
    v = rng.normal(size=3)
    return [float(c) for c in v / np.linalg.norm(v)]


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    return q if np.linalg.det(q) > 0 else -q


def _inertia(rng: np.random.Generator, mass: float) -> dict[str, float]:
    """Draw a valid COM inertia: rotated principal moments obeying the triangle inequality."""
    p1, p2 = rng.uniform(0.004, 0.05, 2) * mass
    low, high = abs(p1 - p2), p1 + p2
    p3 = low + (high - low) * rng.uniform(0.1, 0.9)
    rot = _rotation(rng)
    tensor = rot @ np.diag([p1, p2, p3]) @ rot.T
    keys = {"ixx": (0, 0), "iyy": (1, 1), "izz": (2, 2), "ixy": (0, 1), "ixz": (0, 2)}
    out = {k: float(tensor[i, j]) for k, (i, j) in keys.items()}
    out["iyz"] = float(tensor[1, 2])
    return out


def _per_dof(rng: np.random.Generator, nv: int, low: float, high: float) -> Any:
    if nv == 1 or rng.random() < 0.3:
        return float(rng.uniform(low, high))
    return [float(v) for v in rng.uniform(low, high, nv)]


def _joint(rng: np.random.Generator, kind: str, name: str) -> dict[str, Any]:
    joint: dict[str, Any] = {"name": name, "type": kind}
    if kind in ("revolute", "prismatic"):
        joint["axis"] = _unit(rng)
    if kind == "spherical":
        joint["sequence"] = str(rng.choice(SEQUENCES))
    if kind == "fixed":
        return joint
    nv = 3 if kind == "spherical" else 1
    joint["actuated"] = bool(rng.random() < 0.6)
    if rng.random() < 0.4:
        joint["stiffness"] = _per_dof(rng, nv, 0.5, 20.0)
    if rng.random() < 0.3:
        joint["rest"] = _per_dof(rng, nv, -0.5, 0.5)
    if rng.random() < 0.4:
        joint["damping"] = _per_dof(rng, nv, 0.05, 2.0)
    return joint


def _link(rng: np.random.Generator, name: str, kind: str, mass_param: bool) -> dict[str, Any]:
    mass = float(rng.uniform(0.5, 3.0))
    link: dict[str, Any] = {
        "name": name,
        "joint": _joint(rng, kind, f"{name}_j"),
        "offset": _vec(rng, 0.4),
        "rpy": _vec(rng, math.pi),
        "com": _vec(rng, 0.2),
        "inertia": _inertia(rng, mass),
    }
    if mass_param:  # m_a defaults to 1.0: the same mass, written as an expression
        link["mass"] = f"m_a*{mass!r}"
    else:
        link["mass"] = mass
    if rng.random() < 0.15:
        del link["offset"]
    if rng.random() < 0.15:
        del link["rpy"]
    return link


def _placement(rng: np.random.Generator, scale: float) -> dict[str, list[float]]:
    return {"position": _vec(rng, scale), "rpy": _vec(rng, math.pi)}


def _kinds(rng: np.random.Generator, n: int, kinds: Sequence[str]) -> list[str]:
    chosen = [str(rng.choice(list(kinds))) for _ in range(n)]
    movable = [k for k in kinds if k != "fixed"]
    if movable and all(k == "fixed" for k in chosen):
        chosen[int(rng.integers(n))] = str(rng.choice(movable))
    return chosen


def random_topology_dict(
    seed: int,
    max_arms: int = 3,
    max_links: int = 7,
    kinds: Sequence[str] = JOINT_KINDS,
) -> dict[str, Any]:
    """Return the plain data of a random topology (see :func:`random_topology_yaml`)."""
    rng = np.random.default_rng(seed)
    use_params = bool(rng.random() < 0.5)
    data: dict[str, Any] = {"name": f"random_{seed}", "description": f"random topology {seed}"}
    if use_params:
        data["gravity"] = [0.0, "-g*sin(tilt)", "-g*cos(tilt)"]
        data["parameters"] = {
            "g": {"value": 9.81, "unit": "m/s^2"},
            "tilt": {"value": float(rng.uniform(-0.5, 0.5)), "unit": "rad"},
            "m_a": {"value": 1.0, "unit": "1", "description": "mass scale"},
            "l_a": {"value": float(rng.uniform(0.1, 0.4)), "unit": "m"},
        }
    else:
        data["gravity"] = [float(v) for v in rng.normal(0.0, 1.0, 3) + np.array([0.0, 0.0, -9.81])]
    arms = []
    for a in range(int(rng.integers(1, max_arms + 1))):
        n = int(rng.integers(1, max_links + 1))
        links = [
            _link(rng, f"a{a}_l{k}", kind, use_params and rng.random() < 0.3)
            for k, kind in enumerate(_kinds(rng, n, kinds))
        ]
        if use_params and len(links) > 1:
            links[1]["offset"] = [0.0, "l_a/2", "-l_a"]
        arm: dict[str, Any] = {"name": f"arm{a}", "links": links}
        if rng.random() < 0.85:
            arm["base"] = _placement(rng, 1.0)
        if rng.random() < 0.85:
            arm["tip"] = _placement(rng, 0.3)
        arms.append(arm)
    data["arms"] = arms
    return data


def random_topology_yaml(
    seed: int,
    max_arms: int = 3,
    max_links: int = 7,
    kinds: Sequence[str] = JOINT_KINDS,
) -> str:
    """YAML text of a random valid topology: 1..max_arms arms of 1..max_links links."""
    data = random_topology_dict(seed, max_arms, max_links, kinds)
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None)


def _angle_ranges(topology: Topology) -> list[tuple[float, float]]:
    """Give the sampling range of each q entry; spherical joints avoid gimbal lock."""
    out: list[tuple[float, float]] = []
    for joint in topology.joints:
        if joint.kind == "revolute":
            out.append((-math.pi, math.pi))
        elif joint.kind == "prismatic":
            out.append((-0.5, 0.5))
        elif joint.kind == "spherical":
            proper = joint.sequence[0] == joint.sequence[2]  # singular at q2 = 0, pi
            middle = (0.35, math.pi - 0.35) if proper else (-1.2, 1.2)
            out.extend([(-math.pi, math.pi), middle, (-math.pi, math.pi)])
    return out


def random_state(
    topology: Topology, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random ``(q, qd, tau)``; spherical middle angles stay away from singularities."""
    topology = topology.pseudo_joints_welded()  # pseudo joints are no coordinates
    ranges = _angle_ranges(topology)
    q = np.array([rng.uniform(lo, hi) for lo, hi in ranges])
    qd = rng.normal(0.0, 1.0, topology.nv)
    tau = rng.normal(0.0, 2.0, len(topology.actuated_dofs))
    return q, qd, tau


__all__ = [
    "JOINT_KINDS",
    "SEQUENCES",
    "random_state",
    "random_topology_dict",
    "random_topology_yaml",
]
