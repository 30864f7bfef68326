"""What the animation draws, in each body's own frame: solids, joint axes, grasp frames.

Bodies are the run's posed bodies (runtime.columns.bodies: every link by name, then
``load0``, ``load1``, ...), each posed in the CSV by its frame's origin (m, world) and ZYX
Euler angles (rad). A body with mass is drawn as the uniform box of the same mass and
principal moments about its centre of mass (its edges solved from the moments, with a
floor for a point mass or a degenerate, flat inertia); a rolling base's wheel as a
cylinder of its radius, about its y axis (the spin axis, docs/topology.md), its width
from the diametral moment. Massless links are not solids; their joints' axes still show.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from soagen.model.expressions import Scalar, evaluate_float
from soagen.model.topology import Arm, Inertia, Link, Topology, load_body

FLOOR_FRACTION = 0.02
"""Smallest edge of a solid, as a fraction of the model's size (m/m): a point mass or a
flat inertia still shows as a small solid."""

CYLINDER_SIDES = 24
"""Facets around a wheel's cylinder."""

AXIS_KINDS = ("revolute", "prismatic")
"""Joints whose axis is drawn (a rolling contact shows as its wheel; pseudo joints are
held at zero and have no physical axis)."""


@dataclass(frozen=True)
class Solid:
    """A body's displayed solid: a closed triangle mesh in the body's frame (m).

    ``triangles`` index ``vertices`` and are oriented outward (counter-clockwise seen from
    outside), so that the mesh encloses a positive volume.
    """

    body: str
    label: str
    kind: str
    vertices: np.ndarray
    triangles: np.ndarray


@dataclass(frozen=True)
class JointAxis:
    """A joint's axis: a unit vector in the frame of ``body`` (its link), through its origin."""

    body: str
    joint: str
    kind: str
    axis: tuple[float, float, float]


@dataclass(frozen=True)
class GraspFrame:
    """A grasp frame on a load: its origin (m) and rotation in the load's frame L."""

    body: str
    arm: str
    kind: str
    position: tuple[float, float, float]
    rotation: tuple[tuple[float, float, float], ...]


def parameter_values(topology: Topology, overrides: Mapping[str, float]) -> dict[str, float]:
    """The parameters' values: the topology's defaults with a scenario's ``overrides``."""
    values = {par.name: float(par.default) for par in topology.parameters}
    values.update({k: float(v) for k, v in overrides.items()})
    return values


def rpy_matrix(rpy: tuple[float, float, float]) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) for (roll, pitch, yaw) in rad."""
    return zyx_matrix(rpy[2], rpy[1], rpy[0])


def zyx_matrix(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll): the rotation of the CSV's ZYX Euler angles (rad)."""
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def equivalent_box(mass: float, inertia: np.ndarray, floor: float) -> tuple[np.ndarray, np.ndarray]:
    """Edges (m) and principal axes (columns, body axes) of the uniform box of equal inertia.

    A uniform box of edges (a, b, c) has I_1 = m (b^2 + c^2) / 12 and cyclically, so
    a^2 = 6 (I_2 + I_3 - I_1) / m; an edge below ``floor`` (a point mass, or moments on
    the edge of the triangle inequality) is set to ``floor``.
    """
    if not (np.all(np.isfinite(inertia)) and math.isfinite(mass)):
        return np.full(3, floor), np.eye(3)  # no size to show: the floor, body axes
    moments, axes = np.linalg.eigh(0.5 * (inertia + inertia.T))
    total = float(np.sum(moments))
    squares = 6.0 * (total - 2.0 * moments) / mass if mass > 0 else np.zeros(3)
    edges = np.sqrt(np.clip(squares, 0.0, None))
    edges = np.where(np.isfinite(edges) & (edges > floor), edges, floor)
    if np.linalg.det(axes) < 0:  # a right-handed frame
        axes[:, 2] = -axes[:, 2]
    return edges, axes


def box_mesh(
    centre: np.ndarray, axes: np.ndarray, edges: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The 8 corners and 12 outward triangles of a box (centre, axes as columns, edges)."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    vertices = centre + (signs * (edges / 2.0)) @ axes.T
    faces = [  # corner index = 4 i_x + 2 i_y + i_z; each face counter-clockwise from outside
        (0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)
    ]  # fmt: skip
    triangles = [t for a, b, c, d in faces for t in ((a, b, c), (a, c, d))]
    return vertices, np.array(triangles, dtype=int)


def cylinder_mesh(
    centre: np.ndarray, radius: float, width: float, sides: int = CYLINDER_SIDES
) -> tuple[np.ndarray, np.ndarray]:
    """A closed prism of ``sides`` facets about the body's y axis (a wheel), outward."""
    angles = 2.0 * np.pi * np.arange(sides) / sides
    ring = np.column_stack([radius * np.cos(angles), np.zeros(sides), radius * np.sin(angles)])
    half = np.array([0.0, width / 2.0, 0.0])
    vertices = np.vstack([ring - half, ring + half, [-half, half]]) + centre
    triangles = []
    for k in range(sides):
        n = (k + 1) % sides
        triangles += [(k, sides + n, n), (k, sides + k, sides + n)]  # the tread
        triangles += [(2 * sides, k, n), (2 * sides + 1, sides + n, sides + k)]  # the sides
    return vertices, np.array(triangles, dtype=int)


def _inertia(inertia: Inertia, env: Mapping[str, float]) -> np.ndarray:
    return np.array([[evaluate_float(v, env) for v in row] for row in inertia.rows()])


def _vec(values: tuple[Scalar, Scalar, Scalar], env: Mapping[str, float]) -> np.ndarray:
    return np.array([evaluate_float(v, env) for v in values])


def wheel_solid(link: Link, arm: Arm, env: Mapping[str, float], floor: float) -> Solid:
    """A rolling base's wheel: a cylinder of the base's radius about the wheel's y axis.

    Its width w is that of the uniform cylinder of the wheel's mass and diametral moment
    I_d = m (3 R^2 + w^2) / 12 (the mean of ixx and izz), at least ``floor``.
    """
    assert arm.rolling is not None
    radius = evaluate_float(arm.rolling.radius, env)
    mass = evaluate_float(link.mass, env)
    inertia = _inertia(link.inertia, env)
    diametral = 0.5 * (inertia[0, 0] + inertia[2, 2])
    square = 12.0 * diametral / mass - 3.0 * radius**2 if mass > 0 else 0.0
    width = max(math.sqrt(square) if square > 0 else 0.0, floor)
    vertices, triangles = cylinder_mesh(_vec(link.com, env), radius, width)
    return Solid(link.name, link.name, "cylinder", vertices, triangles)


def solids(topology: Topology, env: Mapping[str, float], size: float) -> list[Solid]:
    """Every drawn body's solid: wheels as cylinders, other bodies with mass as boxes."""
    floor = FLOOR_FRACTION * size
    out = []
    for arm in topology.arms:
        wheel = arm.rolling.wheel if arm.rolling is not None else -1
        for k, link in enumerate(arm.links):
            if k == wheel:
                out.append(wheel_solid(link, arm, env, floor))
                continue
            mass = evaluate_float(link.mass, env)
            if mass > 0:
                edges, axes = equivalent_box(mass, _inertia(link.inertia, env), floor)
                vertices, triangles = box_mesh(_vec(link.com, env), axes, edges)
                out.append(Solid(link.name, link.name, "box", vertices, triangles))
    for j, load in enumerate(topology.loads):
        mass = evaluate_float(load.mass, env)
        edges, axes = equivalent_box(mass, _inertia(load.inertia, env), floor)
        vertices, triangles = box_mesh(_vec(load.com, env), axes, edges)
        out.append(Solid(load_body(j), load.name, "box", vertices, triangles))
    return out


def joint_axes(topology: Topology) -> list[JointAxis]:
    """The axes of the revolute and prismatic joints, each in its own link's frame.

    The joint's axis is fixed in both the parent's joint frame and the link's frame (at
    zero position they coincide), so the link's world pose places it.
    """
    return [
        JointAxis(link.name, link.joint.name, link.joint.kind, link.joint.axis)
        for arm in topology.arms
        for link in arm.links
        if link.joint.kind in AXIS_KINDS
    ]


def _triple(values: np.ndarray) -> tuple[float, float, float]:
    return (float(values[0]), float(values[1]), float(values[2]))


def grasp_frames(topology: Topology, env: Mapping[str, float]) -> list[GraspFrame]:
    """Every grasp's frame in its load's frame (the first holds the load, the rest close loops)."""
    out = []
    for j, load in enumerate(topology.loads):
        for grasp in load.grasps:
            rotation = rpy_matrix(_triple(_vec(grasp.rpy, env)))
            rows = tuple(_triple(row) for row in rotation)
            position = _triple(_vec(grasp.position, env))
            out.append(GraspFrame(load_body(j), grasp.arm, grasp.kind, position, rows))
    return out
