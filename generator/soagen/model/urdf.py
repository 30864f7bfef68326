"""URDF arms: one chain of a URDF file, root link -> tip link, as soagen's YAML arm form.

:func:`read_urdf_arm` turns the chain into the plain data a topology file holds under
``arms:`` (the same dicts and lists; docs/topology.md, "URDF arms"), so every later stage
(validation, loads, grasps, forces, parameters, generation) treats it as a YAML arm.
:func:`expand_urdf_arms` replaces the topology entries ``{name, urdf, root, tip, ...}``
by that form before the topology is validated; ``soagen import`` (:func:`import_command`)
prints it.

The URDF is read with yourdfpy (no scene graph, no meshes); lxml (yourdfpy's XML parser)
gives the line of every element for the one-line errors ``file:line: problem (fix)``.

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
common centre of mass in its link frame, and the next moving joint's origin and the tip
link's frame are composed through them.

Joint limits are not modelled by soagen: :class:`UrdfArm` keeps them (``limits``) and
``soagen import`` prints them as comments. Coulomb friction is added to the damping as
friction / friction_speed (a linear damper equal to the friction at that speed).
"""

from __future__ import annotations

import argparse
import difflib
import hashlib
import io
import math
import re
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from soagen.model.topology import TopologyError

if TYPE_CHECKING:
    from soagen.model.topology import _Located

URDF_ARM_KEYS: dict[str, str] = {
    "name": "arm name, unique in the model",
    "urdf": "URDF file, relative to the topology file",
    "root": "the link the arm's base frame is (default: the URDF's root link)",
    "tip": "the link whose frame is the arm's tip frame (default: where the chain ends or "
    "branches)",
    "base": "the root link's frame in the world (position, rpy; or body: a link)",
    "prefix": "prepended to every link and joint name (two arms from one URDF need it)",
    "actuated": "the chain's joints are inputs tau (default true)",
    "friction": "add the URDF's Coulomb friction to the damping (default true)",
    "friction_speed": "speed (rad/s or m/s) at which the added damper gives the friction "
    "torque: damping += friction / friction_speed (default 1)",
}
"""The keys of a URDF arm entry of a topology file, with their meaning."""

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


@dataclass(frozen=True)
class UrdfArm:
    """A URDF chain in soagen's YAML arm form, and what the conversion did.

    ``arm`` is the plain data of one ``arms:`` entry (links with joint type, axis,
    damping, offset, rpy, mass, com, inertia in the link frame; the tip frame in the last
    link's frame). ``merged`` pairs every URDF link folded into a soagen link with that
    link; ``locked`` names the off-chain moving joints welded at their zero position.
    """

    arm: dict[str, Any]
    source: str
    root: str
    tip: str
    limits: tuple[JointLimits, ...]
    merged: tuple[tuple[str, str], ...]
    locked: tuple[str, ...]


# ----------------------------------------------------------------------------- frames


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


# ----------------------------------------------------------------------------- reading


@dataclass
class _Source:
    """The URDF file, its element lines, its raw origins, and yourdfpy's model."""

    file: str
    lines: dict[tuple[str, str], int]
    origins: dict[str, tuple[list[float], list[float]]]
    model: Any

    def error(self, kind: str, name: str, problem: str, fix: str) -> TopologyError:
        """A TopologyError at the line of element ``<kind name=...>`` of the URDF."""
        return TopologyError(self.file, self.lines.get((kind, name)), problem, fix)


def _numbers(text: str | None, count: int) -> list[float] | None:
    """``count`` finite floats of an attribute, or None if it does not hold them."""
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        return None
    if len(values) != count or not all(math.isfinite(v) for v in values):
        return None
    return values


_NUMERIC_ATTRIBUTES: dict[str, tuple[tuple[str, int], ...]] = {
    "origin": (("xyz", 3), ("rpy", 3)),
    "axis": (("xyz", 3),),
    "mass": (("value", 1),),
    "inertia": tuple((k, 1) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")),
    "limit": (("lower", 1), ("upper", 1), ("velocity", 1), ("effort", 1)),
    "dynamics": (("damping", 1), ("friction", 1)),
    "mimic": (("multiplier", 1), ("offset", 1)),
}


_CACHE: dict[tuple[str, str], _Source] = {}
"""Parsed URDFs by (path, sha256 of the bytes): two arms of one file parse it once."""


def _read(file: str) -> _Source:
    """Parse the URDF ``file`` (cached by content): one-line errors at the URDF's lines.

    lxml (strict) gives the lines and checks what yourdfpy would misread or default
    silently (numbers, a missing inertia entry); yourdfpy then reads the same bytes.
    """
    path = Path(file)
    try:
        exists = path.is_file()
    except (OSError, ValueError, UnicodeError):  # a NUL byte, an unencodable name, ...
        exists = False
    if not exists:
        raise TopologyError(
            file,
            None,
            "no such URDF file",
            "check the path (relative to the topology file)",
        )
    try:
        import yourdfpy
        from lxml import etree
    except ImportError as exc:
        raise TopologyError(
            file,
            None,
            f"reading URDF arms needs yourdfpy ({exc})",
            "pip install yourdfpy==0.0.60",
        ) from exc

    try:
        data = path.read_bytes()
    except OSError as exc:
        raise TopologyError(file, None, f"cannot read: {exc}", "check the path") from exc
    key = (file, hashlib.sha256(data).hexdigest())
    if key in _CACHE:
        return _CACHE[key]
    parser = etree.XMLParser(remove_blank_text=True, resolve_entities=False, no_network=True)
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as exc:
        raise TopologyError(
            file, exc.lineno, f"not valid XML: {exc.msg}", "fix the URDF's XML syntax"
        ) from exc
    if root.tag != "robot":
        raise TopologyError(
            file,
            root.sourceline,
            f"the top element is <{root.tag}>, not <robot>",
            "give a URDF file",
        )
    lines: dict[tuple[str, str], int] = {}
    origins: dict[str, tuple[list[float], list[float]]] = {}
    for element in root:
        if element.tag not in ("link", "joint"):
            continue
        name = element.get("name")
        if not name:
            raise TopologyError(
                file,
                element.sourceline,
                f"a <{element.tag}> has no name",
                "give it a name attribute",
            )
        if (element.tag, name) in lines:
            raise TopologyError(
                file,
                element.sourceline,
                f"duplicate {element.tag} name {name!r} (first on line "
                f"{lines[(element.tag, name)]})",
                f"give every {element.tag} its own name",
            )
        lines[(element.tag, name)] = element.sourceline
        if element.tag == "joint":
            for tag in ("parent", "child"):
                sub = element.find(tag)
                if sub is None or not sub.get("link"):
                    raise TopologyError(
                        file,
                        element.sourceline,
                        f"joint {name!r} has no <{tag} link=...>",
                        f"name its {tag} link",
                    )
        for sub in element.iter():
            for attribute, count in _NUMERIC_ATTRIBUTES.get(sub.tag, ()):
                text = sub.get(attribute)
                if text is not None and _numbers(text, count) is None:
                    raise TopologyError(
                        file,
                        sub.sourceline,
                        f"<{sub.tag} {attribute}={text!r}> of {element.tag} {name!r} is not "
                        f"{count} finite number{'s' if count > 1 else ''}",
                        "write plain decimal numbers separated by spaces",
                    )
        inertia = element.find("inertial/inertia") if element.tag == "link" else None
        if element.tag == "link" and element.find("inertial") is not None:
            missing = [
                k for k in ("ixx", "iyy", "izz") if inertia is None or inertia.get(k) is None
            ]
            if element.find("inertial/mass") is None or missing:
                what = (
                    "<mass value=...>"
                    if element.find("inertial/mass") is None
                    else (f"inertia {missing[0]}")
                )
                raise TopologyError(
                    file,
                    element.find("inertial").sourceline,
                    f"the <inertial> of link {name!r} has no {what}",
                    "give the mass and all six inertia entries (ixx ixy ixz iyy iyz izz)",
                )
        if element.tag == "joint":
            origin = element.find("origin")
            xyz = _numbers(origin.get("xyz", "0 0 0"), 3) if origin is not None else [0.0] * 3
            rpy = _numbers(origin.get("rpy", "0 0 0"), 3) if origin is not None else [0.0] * 3
            origins[name] = (xyz or [0.0] * 3, rpy or [0.0] * 3)
    try:
        model = yourdfpy.URDF.load(
            io.BytesIO(data),
            build_scene_graph=False,
            build_collision_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
        )
    except Exception as exc:  # a third-party parser: whatever it raises is one line
        raise TopologyError(
            file, None, f"yourdfpy cannot read it: {type(exc).__name__}: {exc}", "check the URDF"
        ) from exc
    if len(_CACHE) >= 32:
        _CACHE.clear()
    _CACHE[key] = _Source(file, lines, origins, model)
    return _CACHE[key]


# ----------------------------------------------------------------------------- the chain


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
    com = sum(m * c for m, c, _ in parts) / mass if mass > 0 else np.zeros(3)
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


def read_urdf_arm(
    file: str | Path,
    root: str | None = None,
    tip: str | None = None,
    *,
    name: str = "arm",
    prefix: str = "",
    base: Mapping[str, Any] | None = None,
    actuated: bool = True,
    friction: bool = True,
    friction_speed: float = 1.0,
) -> UrdfArm:
    """The chain ``root`` -> ``tip`` of the URDF ``file`` as soagen's YAML arm form.

    ``root`` defaults to the URDF's root link, ``tip`` to the link where the chain from
    the root ends or branches. The arm's base frame is the root link's frame (placed by
    ``base``, copied as the arm's base placement), its tip frame the tip link's frame.
    Link and joint names are the URDF's (characters outside ``[A-Za-z0-9_]`` replaced by
    ``_``) with ``prefix`` in front. Damping is the URDF's plus, with ``friction``, its
    Coulomb friction divided by ``friction_speed`` (rad/s or m/s). Every problem is a
    :class:`TopologyError` at the URDF's line.
    """
    src = _read(str(file))
    tree = _tree(src)
    root = tree.known(root, "root")
    tip = tree.known(tree.default_tip(root) if tip is None else tip, "tip")
    moving = _check_chain(src, tree.path(root, tip), root, tip)
    bodies, locked = _bodies(tree, moving)
    inertias = [_body_inertia(tree, frames) for frames in bodies]
    _check_masses(src, moving, inertias)
    out_links: list[dict[str, Any]] = []
    limits: list[JointLimits] = []
    merged: list[tuple[str, str]] = []
    used: dict[str, str] = {}
    for k, joint in enumerate(moving):
        mass, com, inertia, _ = inertias[k]
        link_name, joint_name = prefix + _valid_name(joint.child), prefix + _valid_name(joint.name)
        for new, old in ((link_name, joint.child), (joint_name, joint.name)):
            if used.setdefault(new, old) != old:
                raise src.error(
                    "joint",
                    joint.name,
                    f"URDF names {used[new]!r} and {old!r} both become {new!r}",
                    "rename one of them in the URDF (soagen names are ASCII letters, digits, _)",
                )
        # The joint frame in the previous body's frame (the root's for the first joint):
        # through the fixed joints before it, or exactly the URDF's numbers without any.
        if k == 0:
            T_parent, walk = np.eye(4), joint.parent
            while walk != root:
                T_parent = _origin(tree.parent_joint[walk]) @ T_parent
                walk = tree.parent_joint[walk].parent
            composed = joint.parent != root
        else:
            T_parent = bodies[k - 1][joint.parent]
            composed = joint.parent != moving[k - 1].child
        if composed:
            T = T_parent @ _origin(joint)
            offset, rpy = _vec(T[:3, 3]), matrix_rpy(T[:3, :3])
        else:
            offset, rpy = (_vec(v) for v in src.origins[joint.name])
        damping, coulomb = _damping(src, joint)
        if friction and coulomb:
            damping += coulomb / friction_speed
        entry: dict[str, Any] = {
            "name": joint_name,
            "type": "revolute" if joint.type == "continuous" else joint.type,
            "axis": _vec(np.asarray(joint.axis, dtype=float)),
            "actuated": bool(actuated),
        }
        if damping:
            entry["damping"] = damping
        link_entry: dict[str, Any] = {"name": link_name, "joint": entry}
        if any(offset):
            link_entry["offset"] = offset
        if any(rpy):
            link_entry["rpy"] = rpy
        link_entry["mass"] = mass
        if any(com):
            link_entry["com"] = _vec(com)
        if np.any(inertia != 0.0):
            link_entry["inertia"] = _inertia_entry(inertia)
        out_links.append(link_entry)
        limits.append(_limits(joint, joint_name, coulomb))
        merged.extend((n, link_name) for n in bodies[k] if n != joint.child)
    arm: dict[str, Any] = {"name": name}
    if base is not None:
        arm["base"] = dict(base)
    arm["links"] = out_links
    T_tip = bodies[-1][tip]  # after the last moving joint only fixed joints lead to the tip
    tip_entry: dict[str, Any] = {}
    if any(T_tip[:3, 3]):
        tip_entry["position"] = _vec(T_tip[:3, 3])
    if not np.array_equal(T_tip[:3, :3], np.eye(3)):
        tip_entry["rpy"] = matrix_rpy(T_tip[:3, :3])
    if tip_entry:
        arm["tip"] = tip_entry
    return UrdfArm(
        arm=arm,
        source=src.file,
        root=root,
        tip=tip,
        limits=tuple(limits),
        merged=tuple(merged),
        locked=tuple(locked),
    )


# ----------------------------------------------------------------------------- topology hook


def _urdf_path(value: str, topology_file: str) -> str:
    """``value`` relative to the topology file's folder (the working folder for strings)."""
    path = Path(value)
    if path.is_absolute() or topology_file.startswith("<"):
        return str(path)
    return str(Path(topology_file).parent / path)


def expand_urdf_arms(document: Any, doc: _Located) -> Any:
    """``document`` (a topology's plain data) with every URDF arm entry in YAML arm form.

    An entry of ``arms`` with the key ``urdf`` is replaced by :func:`read_urdf_arm`'s
    ``arm``; everything else is returned unchanged (and the document itself when it has
    no URDF arm), so the usual validation follows. ``doc`` locates the entry's lines.
    Raises :class:`TopologyError` at the entry's line (entry keys) or at the URDF's line.
    """
    if not isinstance(document, dict) or not isinstance(document.get("arms"), list):
        return document
    arms = document["arms"]
    if not any(isinstance(a, dict) and "urdf" in a for a in arms):
        return document
    out_arms: list[Any] = []
    names: dict[str, tuple[str, int]] = {}  # soagen link/joint name -> (arm, index)
    for i, entry in enumerate(arms):
        if not (isinstance(entry, dict) and "urdf" in entry):
            out_arms.append(entry)
            continue
        where = ("arms", i)
        for key in entry:
            if key not in URDF_ARM_KEYS:
                close = difflib.get_close_matches(key, list(URDF_ARM_KEYS), n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                raise doc.error(
                    (*where, key),
                    f"unknown key {key!r} in the URDF arm arms[{i}]",
                    f"{hint}allowed keys: {', '.join(sorted(URDF_ARM_KEYS))}",
                )
        for key, kind in (
            ("urdf", str),
            ("root", str),
            ("tip", str),
            ("prefix", str),
            ("actuated", bool),
            ("friction", bool),
        ):
            if key in entry and not isinstance(entry[key], kind):
                raise doc.error(
                    (*where, key),
                    f"arms[{i}].{key} must be {'a string' if kind is str else 'true or false'}",
                    "see docs/topology.md, URDF arms",
                )
        speed = entry.get("friction_speed", 1.0)
        if isinstance(speed, bool) or not isinstance(speed, int | float) or not speed > 0:
            raise doc.error(
                (*where, "friction_speed"),
                f"arms[{i}].friction_speed must be a number > 0 (rad/s or m/s)",
                "give the speed at which the damper equals the Coulomb friction, e.g. 1",
            )
        if "base" in entry and not isinstance(entry["base"], dict):
            raise doc.error(
                (*where, "base"), f"arms[{i}].base must be a mapping", "write {position: [...]}"
            )
        label = entry.get("name", f"arms[{i}]")
        try:
            arm = read_urdf_arm(
                _urdf_path(entry["urdf"], doc.file),
                entry.get("root"),
                entry.get("tip"),
                name=entry.get("name", ""),
                prefix=entry.get("prefix", ""),
                base=entry.get("base"),
                actuated=entry.get("actuated", True),
                friction=entry.get("friction", True),
                friction_speed=float(speed),
            )
        except TopologyError as exc:  # at the entry, naming the URDF's file and line
            urdf_at = f"{exc.file}:{exc.line}" if exc.line is not None else exc.file
            problem = f"arm {label!r}: {urdf_at}: {exc.problem}"
            key = exc.key if isinstance(exc, UrdfError) and exc.key in entry else "urdf"
            raise doc.error((*where, key), problem, exc.fix) from exc
        for link in arm.arm["links"]:
            for new in (link["name"], link["joint"]["name"]):
                if new in names and names[new][1] != i:
                    raise doc.error(
                        (*where, "urdf"),
                        f"arm {label!r} has the name {new!r}, as arm {names[new][0]!r} has",
                        "give the arms different prefix: values (e.g. prefix: left_)",
                    )
                names[new] = (str(label), i)
        if "name" not in entry:
            del arm.arm["name"]  # the schema then reports the missing name at the entry
        out_arms.append(arm.arm)
    return {**document, "arms": out_arms}


# ----------------------------------------------------------------------------- import


def _num(value: float) -> str:
    """A float as YAML that reads back as the same float."""
    text = repr(float(value))
    return "0.0" if text == "-0.0" else text


def _flow(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return _num(value)
    if isinstance(value, str):
        return value if _NAME_RE.match(value) else repr(value)
    if isinstance(value, list):
        return "[" + ", ".join(_flow(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_flow(v)}" for k, v in value.items()) + "}"
    raise TypeError(type(value))


def _limit_comment(limit: JointLimits) -> str:
    unit, rate, force = ("m", "m/s", "N") if limit.kind == "prismatic" else ("rad", "rad/s", "N m")
    parts = []
    if limit.kind == "continuous":
        parts.append("continuous")
    elif limit.lower is not None or limit.upper is not None:
        parts.append(f"[{limit.lower}, {limit.upper}] {unit}")
    if limit.velocity is not None:
        parts.append(f"{limit.velocity} {rate}")
    if limit.effort is not None:
        parts.append(f"{limit.effort} {force}")
    if limit.friction:
        parts.append(f"friction {limit.friction} {force}")
    return f"  # URDF {limit.urdf_joint}: " + ", ".join(parts) if parts else ""


def arm_yaml(arm: UrdfArm) -> str:
    """``arm`` as the YAML of one ``arms:`` entry, with the limits and merges as comments.

    Numbers are written so that they read back exactly (shortest round-trip form).
    """
    data = arm.arm
    lines = [
        f"# from {arm.source}: {arm.root} -> {arm.tip}, {len(data['links'])} joints",
        "# joint limits are not enforced by soagen (comments only)",
    ]
    if arm.merged:
        lines.append("# merged: " + ", ".join(f"{old} into {new}" for old, new in arm.merged))
    if arm.locked:
        lines.append("# locked at their zero position: " + ", ".join(arm.locked))
    lines.append(f"- name: {data['name']}")
    if "base" in data:
        lines.append(f"  base: {_flow(data['base'])}")
    lines.append("  links:")
    for link, limit in zip(data["links"], arm.limits, strict=True):
        lines.append(f"    - name: {link['name']}")
        lines.append(f"      joint: {_flow(link['joint'])}{_limit_comment(limit)}")
        for key in ("offset", "rpy", "mass", "com", "inertia"):
            if key in link:
                lines.append(f"      {key}: {_flow(link[key])}")
    if "tip" in data:
        lines.append(f"  tip: {_flow(data['tip'])}")
    return "\n".join(lines) + "\n"


def add_import_arguments(parser: argparse.ArgumentParser) -> None:
    """The arguments of ``soagen import`` on ``parser``."""
    parser.add_argument("urdf", help="URDF file")
    parser.add_argument("--root", help="first link: the arm's base frame (default: the root)")
    parser.add_argument(
        "--tip", help="last link: the arm's tip frame (default: where the chain ends or branches)"
    )
    parser.add_argument("--name", default="arm", help="the arm's name (default: arm)")
    parser.add_argument("--prefix", default="", help="prepended to link and joint names")


def cmd_import(args: argparse.Namespace) -> int:
    """``soagen import``: print the URDF chain as a topology arm; TopologyError exits 2."""
    arm = read_urdf_arm(args.urdf, args.root, args.tip, name=args.name, prefix=args.prefix)
    sys.stdout.write(arm_yaml(arm))
    return 0


def import_command(argv: Sequence[str] | None = None) -> int:
    """``soagen import URDF [--root L --tip L]`` on its own: 0, or 2 after a one-line error."""
    parser = argparse.ArgumentParser(
        prog="soagen import", description="print a URDF chain as a topology arm (YAML)"
    )
    add_import_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return cmd_import(args)
    except TopologyError as exc:
        print(f"soagen: {exc}", file=sys.stderr)
        return 2


__all__ = [
    "URDF_ARM_KEYS",
    "JointLimits",
    "UrdfArm",
    "UrdfError",
    "add_import_arguments",
    "arm_yaml",
    "cmd_import",
    "expand_urdf_arms",
    "import_command",
    "matrix_rpy",
    "read_urdf_arm",
    "rpy_matrix",
]
