"""A URDF chain's conversion: the tree, the chain root -> tip, merged bodies, frames.

Frames and units (SI; URDF and soagen agree on them):

* a URDF joint's ``<origin xyz rpy>`` places its joint frame in the parent link's frame,
  rpy as R = Rz(yaw) Ry(pitch) Rx(roll): soagen's ``offset`` (m, parent axes) and ``rpy``
  (rad); the child link's frame is the joint frame moved by the joint (soagen's O_k);
* ``<axis>`` is in the joint frame, as soagen's ``axis``;
* ``<inertial>``: mass (kg), centre of mass and inertia tensor about it (kg m^2) in the
  frame ``<origin>`` places in the link frame; soagen wants both in link axes, so the
  tensor is rotated, I_link = R I R^T.

Fixed joints are merged as Pinocchio's URDF loader merges them: the links welded to a
moving link (by fixed joints, and off-chain joints locked at their zero position, e.g.
a gripper's fingers) add their mass, centre of mass and inertia to it, combined about the
common centre of mass in its link frame (:func:`_combine`), and the next moving joint's
origin and the tip link's frame are composed through them. :func:`soagen.model.urdf.read_urdf_arm`
puts these pieces together.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from soagen.model.topology import TopologyError
from soagen.model.urdf_read import _Source

MOVING = ("revolute", "continuous", "prismatic")
"""URDF joint types a chain joint may have besides ``fixed``."""

_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class UrdfError(TopologyError):
    """A :class:`TopologyError` in a URDF; ``key`` is the topology entry's key it concerns.

    In a topology file the error is reported at that key's line (``urdf``, ``root`` or
    ``tip``), naming the URDF's file and line in its problem.
    """

    def __init__(
        self, file: str, line: int | None, problem: str, fix: str, key: str = "urdf"
    ) -> None:
        super().__init__(file, line, problem, fix)
        self.key = key


@dataclass(frozen=True)
class JointLimits:
    """A chain joint's URDF ``<limit>`` and Coulomb friction (soagen does not enforce them).

    ``lower``/``upper`` in rad (revolute) or m (prismatic), None for a continuous joint;
    ``velocity`` in rad/s or m/s, ``effort`` in N m or N; ``friction`` in N m or N.
    """

    joint: str
    urdf_joint: str
    kind: str
    lower: float | None
    upper: float | None
    velocity: float | None
    effort: float | None
    friction: float


def rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) of ``rpy = [roll, pitch, yaw]`` (rad)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_rpy(R: np.ndarray) -> list[float]:
    """``[roll, pitch, yaw]`` (rad) with Rz(yaw) Ry(pitch) Rx(roll) = ``R``.

    Yaw is computed from the rows with the roll removed, so that the angles give back
    ``R`` to rounding even at (or near) pitch = +-pi/2, where roll and yaw are not unique.
    """
    roll = math.atan2(R[2, 1], R[2, 2])
    sr, cr = math.sin(roll), math.cos(roll)
    yaw = math.atan2(sr * R[0, 2] - cr * R[0, 1], cr * R[1, 1] - sr * R[1, 2])
    pitch = math.atan2(-R[2, 0], cr * R[2, 2] + sr * R[2, 1])
    return [roll + 0.0, pitch + 0.0, yaw + 0.0]


def _transform(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def _axis_motion(kind: str, axis: np.ndarray, q: float) -> np.ndarray:
    """Homogeneous motion of a revolute/continuous (rotation) or prismatic joint by q."""
    u = axis / np.linalg.norm(axis)
    if kind == "prismatic":
        return _transform(np.eye(3), u * q)
    K = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    R = np.eye(3) + math.sin(q) * K + (1.0 - math.cos(q)) * (K @ K)
    return _transform(R, np.zeros(3))


def _valid_name(name: str) -> str:
    """A URDF name as a soagen name: other characters than ASCII letters, digits, _ -> _."""
    out = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return out if _NAME_RE.match(out) else "_" + out


def _combine(
    parts: list[tuple[float, np.ndarray, np.ndarray]],
) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass and inertia about it of rigidly joined parts (one frame).

    Each part is ``(m, c, I_c)``: mass (kg), centre of mass (m) and inertia about it
    (kg m^2), all in the same axes. One part is returned as it is (no rounding).
    """
    parts = [p for p in parts if p[0] != 0.0 or np.any(p[2] != 0.0)]
    if not parts:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    if len(parts) == 1:
        return parts[0]
    mass = sum(m for m, _, _ in parts)
    com = np.asarray(sum(m * c for m, c, _ in parts)) / mass if mass > 0 else np.zeros(3)
    inertia = np.zeros((3, 3))
    for m, c, I in parts:
        d = c - com
        inertia = inertia + I + m * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return float(mass), com, inertia


def _vec(values: Sequence[float] | np.ndarray) -> list[float]:
    return [float(v) + 0.0 for v in values]


@dataclass
class _Tree:
    """The URDF's links and joints as a tree: parent joint and child joints of each link."""

    src: _Source
    links: dict[str, Any]
    parent_joint: dict[str, Any]
    children: dict[str, list[Any]]
    roots: list[str]

    def known(self, link: str | None, role: str) -> str:
        """``link`` if the URDF has it (the first root link for None), else an error."""
        if link is None:
            return self.roots[0]
        if link not in self.links:
            names = list(self.links)
            close = difflib.get_close_matches(link, names, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise UrdfError(
                self.src.file,
                None,
                f"no link {link!r} (the {role}) in the URDF",
                f"{hint}links: {', '.join(names[:12])}{', ...' if len(names) > 12 else ''}",
                role,
            )
        return link

    def has_moving(self, link: str) -> bool:
        """Whether a moving joint follows ``link``."""
        return any(j.type != "fixed" or self.has_moving(j.child) for j in self.children[link])

    def default_tip(self, root: str) -> str:
        """The link where the chain from ``root`` ends or branches (into moving joints)."""
        tip = root
        while True:
            onward = [
                j for j in self.children[tip] if j.type != "fixed" or self.has_moving(j.child)
            ]
            if len(onward) != 1:
                return tip
            tip = onward[0].child

    def path(self, root: str, tip: str) -> list[Any]:
        """The joints from ``root`` to ``tip``, or the error of a chain that does not connect."""
        out: list[Any] = []
        link = tip
        while link != root:
            if len(out) > len(self.links):
                raise TopologyError(
                    self.src.file,
                    self.src.lines.get(("link", tip)),
                    f"the links above {tip!r} form a loop",
                    "a URDF is a tree: give every link one parent joint",
                )
            if link not in self.parent_joint:
                raise UrdfError(
                    self.src.file,
                    self.src.lines.get(("link", tip)),
                    f"the chain does not connect root {root!r} to tip {tip!r}: going up from "
                    f"the tip ends at {link!r}",
                    "choose a tip link that lies after the root link in the URDF tree",
                    "tip",
                )
            out.append(self.parent_joint[link])
            link = self.parent_joint[link].parent
        return out[::-1]


def _tree(src: _Source) -> _Tree:
    links: dict[str, Any] = {link.name: link for link in src.model.robot.links}
    parent_joint: dict[str, Any] = {}
    children: dict[str, list[Any]] = {n: [] for n in links}
    for joint in src.model.robot.joints:
        for end in (joint.parent, joint.child):
            if end not in links:
                raise src.error(
                    "joint",
                    joint.name,
                    f"joint {joint.name!r} names the unknown link {end!r}",
                    "add the link or fix the name",
                )
        if joint.child in parent_joint:
            raise src.error(
                "joint",
                joint.name,
                f"link {joint.child!r} is the child of joints {parent_joint[joint.child].name!r} "
                f"and {joint.name!r}",
                "a URDF is a tree: give every link one parent joint",
            )
        parent_joint[joint.child] = joint
        children[joint.parent].append(joint)
    roots = [n for n in links if n not in parent_joint]
    if not roots:
        raise TopologyError(src.file, None, "the links form a loop", "a URDF is a tree")
    return _Tree(src, links, parent_joint, children, roots)


def _origin(joint: Any) -> np.ndarray:
    """Homogeneous transform of a joint's ``<origin>``: joint frame in the parent link."""
    return np.asarray(joint.origin, dtype=float) if joint.origin is not None else np.eye(4)


def _check_axis(src: _Source, joint: Any) -> np.ndarray:
    axis = np.asarray(joint.axis, dtype=float)
    if axis.shape != (3,) or not np.all(np.isfinite(axis)) or np.linalg.norm(axis) < 1e-9:
        raise src.error(
            "joint",
            joint.name,
            f"joint {joint.name!r} has the axis {axis.tolist()} without a direction",
            "give <axis xyz=...> a nonzero vector such as 0 0 1",
        )
    return axis


def _refuse_kind(src: _Source, joint: Any, where: str) -> None:
    """Floating, planar and unknown joint types are errors where the chain uses them."""
    if joint.type in ("floating", "planar"):
        raise src.error(
            "joint",
            joint.name,
            f"joint {joint.name!r} is {joint.type} ({where}): soagen arms have fixed bases "
            "and 1-DOF joints",
            f"start the chain after it (root: {joint.child!r}) and place the arm with base:",
        )
    if joint.type not in (*MOVING, "fixed"):
        raise src.error(
            "joint",
            joint.name,
            f"joint {joint.name!r} has the unknown type {joint.type!r}",
            "use revolute, continuous, prismatic or fixed",
        )


def _check_chain(src: _Source, path: list[Any], root: str, tip: str) -> list[Any]:
    """The moving joints of ``path``; errors for refused types, mimics and bad axes."""
    for joint in path:
        _refuse_kind(src, joint, "on the chain")
        if joint.type in MOVING and joint.mimic is not None:
            raise src.error(
                "joint",
                joint.name,
                f"joint {joint.name!r} on the chain mimics {joint.mimic.joint!r}: soagen has no "
                "coupled joints",
                "make it fixed, end the chain before it, or remove its <mimic> to make it an "
                "independent joint",
            )
        if joint.type in MOVING:
            _check_axis(src, joint)
    moving = [j for j in path if j.type in MOVING]
    if not moving:
        raise UrdfError(
            src.file,
            src.lines.get(("link", tip)),
            f"no moving joint between root {root!r} and tip {tip!r}",
            "choose a tip after a revolute, continuous or prismatic joint",
            "tip",
        )
    return moving


def _bodies(tree: _Tree, moving: list[Any]) -> tuple[list[dict[str, np.ndarray]], list[str]]:
    """Per moving joint, every URDF link welded to its child: link -> frame in the body.

    The body of moving joint k is its child link and everything after it up to moving
    joint k+1: fixed joints, and off-chain moving joints locked at zero (a mimic joint at
    its offset, its driver being locked at zero too). Also returns the locked joints.
    """
    src = tree.src
    chain = {j.name for j in moving}
    locked: list[str] = []
    bodies: list[dict[str, np.ndarray]] = []
    for k, joint in enumerate(moving):
        frames = {joint.child: np.eye(4)}
        stack = [joint.child]
        next_joint = moving[k + 1].name if k + 1 < len(moving) else None
        while stack:
            here = stack.pop()
            for child in tree.children[here]:
                if child.name == next_joint:
                    continue
                _refuse_kind(src, child, f"welded to {joint.child!r}")
                motion = np.eye(4)
                if child.type in MOVING:
                    q = 0.0
                    if child.mimic is not None:
                        if child.mimic.joint in chain:
                            raise src.error(
                                "joint",
                                child.name,
                                f"joint {child.name!r} (off the chain) mimics the chain joint "
                                f"{child.mimic.joint!r}: soagen has no coupled joints",
                                "make it fixed, or end the chain before its driver",
                            )
                        q = float(child.mimic.offset or 0.0)
                    motion = _axis_motion(child.type, _check_axis(src, child), q)
                    locked.append(child.name)
                frames[child.child] = frames[here] @ _origin(child) @ motion
                stack.append(child.child)
        bodies.append(frames)
    return bodies, locked


def _body_inertia(
    tree: _Tree, frames: dict[str, np.ndarray]
) -> tuple[float, np.ndarray, np.ndarray, bool]:
    """Mass (kg), centre of mass (m) and inertia about it (kg m^2) in the body's frame.

    The last entry says whether any of the body's links has an ``<inertial>``.
    """
    parts = []
    any_inertial = False
    for link_name, T in frames.items():
        inertial = tree.links[link_name].inertial
        if inertial is None:
            continue
        any_inertial = True
        To = np.asarray(inertial.origin, dtype=float) if inertial.origin is not None else np.eye(4)
        I = (
            np.asarray(inertial.inertia, dtype=float)
            if inertial.inertia is not None
            else np.zeros((3, 3))
        )
        Tc = T @ To  # the inertial frame in the body frame
        R = Tc[:3, :3]
        turned = I.copy() if np.array_equal(R, np.eye(3)) else R @ I @ R.T
        parts.append((float(inertial.mass or 0.0), Tc[:3, 3].copy(), turned))
    mass, com, inertia = _combine(parts)
    return mass, com, inertia, any_inertial


def _inertia_entry(inertia: np.ndarray) -> dict[str, float]:
    out = {"ixx": float(inertia[0, 0]), "iyy": float(inertia[1, 1]), "izz": float(inertia[2, 2])}
    for key, i, j in (("ixy", 0, 1), ("ixz", 0, 2), ("iyz", 1, 2)):
        if inertia[i, j] != 0.0:
            out[key] = float(inertia[i, j])
    return out


def _limits(joint: Any, name: str, coulomb: float) -> JointLimits:
    lim = joint.limit
    bounded = joint.type != "continuous" and lim is not None
    return JointLimits(
        joint=name,
        urdf_joint=joint.name,
        kind=joint.type,
        lower=lim.lower if bounded else None,
        upper=lim.upper if bounded else None,
        velocity=None if lim is None else lim.velocity,
        effort=None if lim is None else lim.effort,
        friction=coulomb,
    )


def _damping(src: _Source, joint: Any) -> tuple[float, float]:
    """The joint's ``<dynamics>`` damping (N m s/rad, N s/m) and friction (N m, N)."""
    dyn = joint.dynamics
    damping = float(dyn.damping) if dyn is not None and dyn.damping is not None else 0.0
    coulomb = float(dyn.friction) if dyn is not None and dyn.friction is not None else 0.0
    if damping < 0.0 or coulomb < 0.0:
        raise src.error(
            "joint",
            joint.name,
            f"joint {joint.name!r} has a negative damping or friction",
            "give values >= 0",
        )
    return damping, coulomb


def _check_masses(
    src: _Source, moving: list[Any], inertias: list[tuple[float, np.ndarray, np.ndarray, bool]]
) -> None:
    """Every moving body has an inertial, mass >= 0, and moves mass (its own or outboard)."""
    carried = np.cumsum([max(m, 0.0) for m, _, _, _ in inertias][::-1])[::-1]
    for joint, (mass, _, inertia, any_inertial), outboard in zip(
        moving, inertias, carried, strict=True
    ):
        if not any_inertial:
            raise src.error(
                "link",
                joint.child,
                f"link {joint.child!r}, moved by joint {joint.name!r}, has no <inertial>",
                'add its <inertial> (mass, origin, inertia); write <mass value="0"/> and a '
                "zero inertia for a massless link",
            )
        if mass < 0.0:
            raise src.error(
                "link",
                joint.child,
                f"link {joint.child!r} has the negative mass {mass} kg",
                "give a mass >= 0",
            )
        if outboard <= 0.0:
            raise src.error(
                "link",
                joint.child,
                f"joint {joint.name!r} moves no mass: link {joint.child!r} and every link after "
                "it have mass 0",
                "give the moving links their <inertial> masses, or make the joint fixed",
            )
        if mass == 0.0 and np.any(inertia != 0.0):
            raise src.error(
                "link",
                joint.child,
                f"link {joint.child!r} has mass 0 but a nonzero inertia",
                "give it its mass, or a zero inertia",
            )


__all__ = ["MOVING", "JointLimits", "UrdfError", "matrix_rpy", "rpy_matrix"]
