"""URDF arms: one chain of a URDF file, root link -> tip link, as soagen's YAML arm form.

:func:`read_urdf_arm` turns the chain into the plain data a topology file holds under
``arms:`` (the same dicts and lists; docs/topology.md, "URDF arms"), so every later stage
(validation, loads, grasps, forces, parameters, generation) treats it as a YAML arm.
:func:`expand_urdf_arms` replaces the topology entries ``{name, urdf, root, tip, ...}``
by that form before the topology is validated; ``soagen import`` (:func:`import_command`)
prints it.

The file is read by :mod:`soagen.model.urdf_read` (lines for the one-line errors
``file:line: problem (fix)``); the chain is found, its fixed joints merged and its
frames composed by :mod:`soagen.model.urdf_chain`, whose docstring gives the frames and
units (SI; URDF and soagen agree on them).

Joint limits are not modelled by soagen: :class:`UrdfArm` keeps them (``limits``) and
``soagen import`` prints them as comments. Coulomb friction is added to the damping as
friction / friction_speed (a linear damper equal to the friction at that speed).
"""

from __future__ import annotations

import argparse
import difflib
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from soagen.model.topology import TopologyError
from soagen.model.urdf_chain import (
    _NAME_RE,
    JointLimits,
    UrdfError,
    _bodies,
    _body_inertia,
    _check_chain,
    _check_masses,
    _damping,
    _inertia_entry,
    _limits,
    _origin,
    _tree,
    _valid_name,
    _vec,
    matrix_rpy,
)
from soagen.model.urdf_read import _read
from soagen.model.yaml_lines import _Located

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
    "UrdfArm",
    "add_import_arguments",
    "arm_yaml",
    "cmd_import",
    "expand_urdf_arms",
    "import_command",
    "read_urdf_arm",
]
