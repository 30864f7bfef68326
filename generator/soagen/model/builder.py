"""Turns a topology document (schema-valid plain data) into the frozen data classes.

The builders check the meaning of what they build as they go (every value a number or
an expression over known parameters, per-kind rules on a joint's keys, a rolling base's
wheel and tire, which keys a force element takes), each problem a
:class:`~soagen.model.topology.TopologyError` at the line of the offending entry. They
are split by what they build: :class:`_Values` (numbers, expressions, 3-vectors, frames,
inertias), :class:`_RollingBuilder` (a rolling base), :class:`_ArmBuilder` (arms, links,
joints), :class:`_LoadBuilder` (loads and grasps), :class:`_ForceBuilder` (force
elements); :class:`_Builder` is all of them. Units are the file's (SI): lengths m,
angles rad, masses kg, inertias kg m^2; frames as in :mod:`soagen.model.topology`.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from soagen.model.expressions import ExpressionError, Scalar, parse_expression
from soagen.model.topology import (
    JOINT_DOF,
    MAX_MAGNITUDE,
    RESERVED_NAMES,
    TERRAIN_COORDINATES,
    ZERO3,
    Arm,
    Attachment,
    ForceElement,
    Grasp,
    Inertia,
    Joint,
    Link,
    Load,
    Parameter,
    Placement,
    Rolling,
    TireLaw,
    Vec3,
)
from soagen.model.yaml_lines import _kind_of, _Located, _where


class _Values:
    """Numbers, expressions over the parameters, 3-vectors, fixed frames and inertias."""

    def __init__(self, doc: _Located, parameter_names: set[str]) -> None:
        self.doc = doc
        self.parameter_names = parameter_names

    def scalar(
        self,
        value: Any,
        path: tuple[Any, ...],
        coordinates: frozenset[str] = frozenset(),
        also: str = "",
    ) -> Scalar:
        """Return a number, or an expression whose names are parameters or ``coordinates``.

        ``also`` says in error messages what the coordinates are.
        """
        if isinstance(value, bool):
            raise self.doc.error(
                path, f"{_where(path)}: expected a number, got {_kind_of(value)}", "write a number"
            )
        if isinstance(value, int | float):
            if not math.isfinite(value):
                raise self.doc.error(path, f"{value!r} is not a finite number", "write a number")
            return float(value)
        try:
            expr = parse_expression(str(value))
        except ExpressionError as exc:
            raise self.doc.error(
                path,
                f"{_where(path)}: {exc}",
                "write a number, a parameter name, or arithmetic of them such as m1*l1**2/12",
            ) from exc
        unknown = sorted(expr.names - self.parameter_names - coordinates)
        if unknown:
            known = sorted(self.parameter_names)
            close = difflib.get_close_matches(unknown[0], [*known, *coordinates], n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            listed = f"defined are: {', '.join(known)}" if known else "none are defined yet"
            if also:
                raise self.doc.error(
                    path,
                    f"{_where(path)}: unknown name {unknown[0]!r}",
                    f"{hint}use a parameter ({listed}) or {also}",
                )
            raise self.doc.error(
                path,
                f"{_where(path)}: unknown parameter {unknown[0]!r}",
                f"{hint}define it under parameters; {listed}",
            )
        return expr

    def vec3(self, value: Any, path: tuple[Any, ...], default: Vec3 = ZERO3) -> Vec3:
        """Return a 3-vector of scalars, or ``default`` when absent."""
        if value is None:
            return default
        x, y, z = (self.scalar(v, (*path, i)) for i, v in enumerate(value))
        return (x, y, z)

    def per_dof(self, value: Any, nv: int, path: tuple[Any, ...]) -> tuple[Scalar, ...]:
        """One scalar per DOF: a list of ``nv`` values, or one value for every DOF."""
        if value is None:
            return (0.0,) * nv
        if isinstance(value, list):
            if len(value) != nv:
                values = "value" if nv == 1 else "values"
                raise self.doc.error(
                    path,
                    f"{_where(path)} has {len(value)} values for a {nv}-DOF joint",
                    f"give {nv} {values} in the list, or one value for every DOF",
                )
            return tuple(self.scalar(v, (*path, i)) for i, v in enumerate(value))
        return (self.scalar(value, path),) * nv

    def placement(self, value: Mapping[str, Any] | None, path: tuple[Any, ...]) -> Placement:
        """Return a fixed frame (base or tip)."""
        value = value or {}
        return Placement(
            self.vec3(value.get("position"), (*path, "position")),
            self.vec3(value.get("rpy"), (*path, "rpy")),
        )

    def unit_axis(self, value: list[float], path: tuple[Any, ...]) -> tuple[float, float, float]:
        """``value`` scaled to unit length; it must have a direction."""
        v = np.asarray(value, dtype=float)
        norm = float(np.linalg.norm(v)) if np.all(np.isfinite(v)) else math.nan
        if not math.isfinite(norm) or norm < 1e-9 or norm > MAX_MAGNITUDE:
            raise self.doc.error(
                path,
                f"axis {str(value)[:60]} has no direction",
                "give a nonzero vector such as [0, 0, 1]; it is normalised",
            )
        x, y, z = (float(c) for c in v / norm)
        return (x, y, z)

    def inertia(self, spec: Mapping[str, Any] | None, path: tuple[Any, ...]) -> Inertia:
        """Return the inertia tensor (all zero when absent)."""
        if spec is None:
            return Inertia(0.0, 0.0, 0.0)
        return Inertia(**{k: self.scalar(v, (*path, k)) for k, v in spec.items()})


class _RollingBuilder(_Values):
    """A rolling base: its :class:`Rolling` record, and the wheel link's rolling joint."""

    def rolling(
        self, base: Mapping[str, Any], links: tuple[Link, ...], path: tuple[Any, ...]
    ) -> Rolling:
        """Return a rolling base; it takes no frame of its own.

        The wheel is the arm's first link that is not prismatic; the prismatic links
        before it (the tire) sit at the contact with frames parallel to the world.
        """
        for key in ("position", "rpy", "body"):
            if key in base:
                raise self.doc.error(
                    (*path, key),
                    f"a rolling base takes no {key}: the contact point moves on the ground",
                    "remove it; the contact's (x, y) are states, the plane is rolling.ground",
                )
        arm_path = path[:-1]
        wheel = next((i for i, ln in enumerate(links) if ln.joint.kind != "prismatic"), None)
        if wheel is None:
            raise self.doc.error(
                (*arm_path, "links"),
                "a rolling arm needs a wheel: a spherical joint after its prismatic tire links",
                "add the wheel link, joint: {type: spherical, sequence: zxy}",
            )
        for i, link in enumerate(links[:wheel]):
            for key, value in (("offset", link.offset), ("rpy", link.rpy)):
                if value != ZERO3:
                    raise self.doc.error(
                        (*arm_path, "links", i, key),
                        f"the tire link {link.name!r} before a rolling wheel takes no {key}: "
                        "the tire's frames sit at the contact, parallel to the world",
                        f"remove {key}",
                    )
        spec = base["rolling"]
        where = (*path, "rolling")
        tires = {ln.joint.name: ln.joint for ln in links[:wheel]}
        tire = spec.get("tire", "")
        if tire and tire not in tires:
            raise self.doc.error(
                (*where, "tire"),
                f"rolling.tire {tire!r} is not a prismatic joint before the wheel "
                f"{links[wheel].name!r}",
                f"name one of: {', '.join(tires) or '(none: add a prismatic link before it)'}",
            )
        if tire and tires[tire].axis != (0.0, 0.0, 1.0):
            raise self.doc.error(
                (*where, "tire"),
                f"the tire joint {tire!r} must slide along world z (axis [0, 0, 1])",
                "give the tire joint axis: [0, 0, 1]",
            )
        for key in ("terrain", "resistance"):
            if key in spec and not tire:
                raise self.doc.error(
                    (*where, key),
                    f"rolling.{key} acts through the tire's normal spring, and no tire is named",
                    "name the vertical tire joint as rolling.tire",
                )
        terrain = spec.get("terrain")
        clash = sorted(self.parameter_names & TERRAIN_COORDINATES)
        if terrain is not None and clash:
            raise self.doc.error(
                (*where, "terrain"),
                f"parameter {clash[0]!r} clashes with the terrain's contact coordinate",
                f"rename the parameter {clash[0]!r}; in a terrain x, y are the contact's",
            )
        law = self.tire_law(spec, tires, tire, where) if "law" in spec else None
        return Rolling(
            law=law,
            radius=self.scalar(spec["radius"], (*where, "radius")),
            ground=self.scalar(spec.get("ground", 0.0), (*where, "ground")),
            line=self.doc.line(where),
            wheel=wheel,
            terrain=None
            if terrain is None
            else self.scalar(
                terrain, (*where, "terrain"), TERRAIN_COORDINATES, "x, y (the contact's)"
            ),
            tire=tire,
            resistance=self.scalar(spec.get("resistance", 0.0), (*where, "resistance")),
            resistance_speed=self.scalar(
                spec.get("resistance_speed", 0.1), (*where, "resistance_speed")
            ),
        )

    def tire_law(
        self,
        spec: Mapping[str, Any],
        tires: Mapping[str, Joint],
        tire: str,
        where: tuple[Any, ...],
    ) -> TireLaw | None:
        """The ``law`` of a rolling base: None for no_slip, else its :class:`TireLaw`.

        A slip law needs the vertical tire (its spring force is the normal load N) and
        names two horizontal prismatic tire joints with orthogonal axes, other than the
        vertical one, neither unilateral.
        """
        law, at = spec["law"], (*where, "law")
        if law["type"] == "no_slip":
            extra = sorted(set(law) - {"type"})
            if extra:
                raise self.doc.error(
                    (*at, extra[0]),
                    f"the no_slip tire law takes no {extra[0]}",
                    "remove it, or use type: magic_formula",
                )
            return None
        missing = [k for k in ("springs", "mu", "C_x", "C_y", "K_x", "K_y", "load_floor")
                   if k not in law]  # fmt: skip
        if missing:
            raise self.doc.error(
                at,
                f"the magic_formula tire law needs {missing[0]}",
                f"add {missing[0]} (docs/topology.md, Tire laws)",
            )
        if not tire:
            raise self.doc.error(
                at,
                "a slip law needs the tire's normal force, and no tire is named",
                "name the vertical tire joint as rolling.tire",
            )
        if not tires[tire].unilateral:
            raise self.doc.error(
                (*where, "tire"),
                f"the tire joint {tire!r} of a slip law must be unilateral (a tire in "
                "tension would give a negative friction limit)",
                "add unilateral: true to its joint",
            )
        springs = tuple(law["springs"])
        for i, name in enumerate(springs):
            joint = tires.get(name)
            if joint is None or name == tire:
                others = [n for n in tires if n != tire]
                raise self.doc.error(
                    (*at, "springs", i),
                    f"law.springs {name!r} is not a horizontal tire joint before the wheel",
                    f"name two of: {', '.join(others) or '(none: add prismatic tire links)'}",
                )
            if abs(joint.axis[2]) > 1e-12 or joint.unilateral:
                raise self.doc.error(
                    (*at, "springs", i),
                    f"the tire spring {name!r} must slide horizontally and be two-way",
                    "give it a horizontal axis such as [1, 0, 0], not unilateral",
                )
        a, b = (tires[n].axis for n in springs)
        if springs[0] == springs[1] or abs(a[0] * b[0] + a[1] * b[1]) > 1e-9:
            raise self.doc.error(
                (*at, "springs"),
                f"law.springs {list(springs)} must be two joints with orthogonal axes",
                "name the longitudinal and the lateral tire joint, e.g. axes [1, 0, 0], [0, 1, 0]",
            )
        values = {k: self.scalar(law[k], (*at, k)) for k in
                  ("mu", "C_x", "C_y", "K_x", "K_y", "load_floor")}  # fmt: skip
        return TireLaw(
            type=law["type"],
            springs=(springs[0], springs[1]),
            speed_floor=self.scalar(law.get("speed_floor", 0.1), (*at, "speed_floor")),
            line=self.doc.line(at),
            **values,
        )

    def rolling_wheel(self, wheel: Link, rolling: Rolling, path: tuple[Any, ...]) -> Link:
        """The first link of a rolling arm: its spherical joint becomes the rolling contact.

        The joint's sequence must be zxy: heading about the ground normal, camber about
        the wheel's forward axis x, spin about its axle y; the link frame is the wheel
        centre, placed by the contact, so the link takes no offset or rpy.
        """
        joint = wheel.joint
        if joint.kind != "spherical" or joint.sequence != "zxy":
            raise self.doc.error(
                (*path, "joint"),
                f"the wheel {wheel.name!r} of a rolling base needs a spherical joint with "
                f"sequence zxy (heading, camber, spin about y), not {joint.kind}"
                + (f" {joint.sequence}" if joint.kind == "spherical" else ""),
                "use joint: {type: spherical, sequence: zxy} for a wheel spinning about y",
            )
        for key, value in (("offset", wheel.offset), ("rpy", wheel.rpy)):
            if value != ZERO3:
                raise self.doc.error(
                    (*path, key),
                    f"the wheel {wheel.name!r} of a rolling base takes no {key}: its frame "
                    "is the wheel centre, radius above the contact",
                    f"remove {key}",
                )
        for key, values in (
            ("actuated", (joint.actuated,)),
            ("stiffness", joint.stiffness),
            ("torque", joint.torque),
        ):
            if any(v not in (0, 0.0, False) for v in values):
                raise self.doc.error(
                    (*path, "joint", key),
                    f"the rolling contact of {wheel.name!r} takes no {key}: the ground "
                    "exerts only contact forces",
                    f"remove {key}; drive the wheel through the joint after it",
                )
        return replace(wheel, joint=replace(joint, kind="rolling", radius=rolling.radius))


class _ArmBuilder(_RollingBuilder):
    """Serial arms: links base to tip with their joints (a rolling base as it says)."""

    def joint(self, spec: Mapping[str, Any], link_name: str, path: tuple[Any, ...]) -> Joint:
        """Return the joint of a link, checking the per-kind rules on its keys."""
        kind = spec["type"]
        nv = JOINT_DOF[kind]
        axis = (0.0, 0.0, 1.0)
        if kind in ("revolute", "prismatic", "pseudo"):
            if "axis" not in spec:
                raise self.doc.error(
                    path, f"{kind} joint without an axis", "add axis: [x, y, z] (joint frame)"
                )
            axis = self.unit_axis(spec["axis"], (*path, "axis"))
        elif "axis" in spec:
            raise self.doc.error(
                (*path, "axis"), f"a {kind} joint takes no axis", "remove the axis key"
            )
        if "sequence" in spec and kind != "spherical":
            raise self.doc.error(
                (*path, "sequence"), f"a {kind} joint takes no sequence", "remove the sequence key"
            )
        sequence = spec.get("sequence", "zxy")
        if kind == "spherical" and (sequence[0] == sequence[1] or sequence[1] == sequence[2]):
            raise self.doc.error(
                (*path, "sequence"),
                f"sequence {sequence!r} repeats an axis in adjacent rotations",
                "use three axes with no neighbours equal, e.g. zxy",
            )
        if kind in ("fixed", "pseudo"):
            for key in ("actuated", "stiffness", "rest", "damping", "torque"):
                if key in spec:
                    raise self.doc.error(
                        (*path, key),
                        f"a {kind} joint has no {'DOF' if kind == 'fixed' else 'motion'} "
                        f"for {key!r}",
                        f"remove {key}, or use a joint type with DOF",
                    )
        if "motion" in spec and kind != "pseudo":
            raise self.doc.error(
                (*path, "motion"), f"a {kind} joint takes no motion", "remove the motion key"
            )
        if spec.get("unilateral") and kind not in ("revolute", "prismatic"):
            raise self.doc.error(
                (*path, "unilateral"),
                f"a {kind} joint cannot be unilateral",
                "use unilateral on a revolute or prismatic joint with a stiffness",
            )
        name_path = (*path, "name") if "name" in spec else (*path[:-1], "name")
        return Joint(
            name=spec.get("name", link_name),
            kind=kind,
            axis=axis,
            sequence=sequence,
            actuated=bool(spec.get("actuated", False)),
            stiffness=self.per_dof(spec.get("stiffness"), nv, (*path, "stiffness")),
            rest=self.per_dof(spec.get("rest"), nv, (*path, "rest")),
            damping=self.per_dof(spec.get("damping"), nv, (*path, "damping")),
            torque=self.per_dof(spec.get("torque"), nv, (*path, "torque")),
            line=self.doc.line(name_path),
            motion=spec.get("motion", "revolute"),
            unilateral=bool(spec.get("unilateral", False)),
        )

    def link(self, spec: Mapping[str, Any], path: tuple[Any, ...]) -> Link:
        """Return one link with its joint."""
        return Link(
            name=spec["name"],
            joint=self.joint(spec["joint"], spec["name"], (*path, "joint")),
            offset=self.vec3(spec.get("offset"), (*path, "offset")),
            rpy=self.vec3(spec.get("rpy"), (*path, "rpy")),
            mass=self.scalar(spec["mass"], (*path, "mass")),
            com=self.vec3(spec.get("com"), (*path, "com")),
            inertia=self.inertia(spec.get("inertia"), (*path, "inertia")),
            line=self.doc.line((*path, "name")),
        )

    def arm(self, spec: Mapping[str, Any], path: tuple[Any, ...]) -> Arm:
        """Return one serial arm."""
        links = tuple(self.link(s, (*path, "links", i)) for i, s in enumerate(spec["links"]))
        base = spec.get("base") or {}
        rolling = None
        if "rolling" in base:
            rolling = self.rolling(base, links, (*path, "base"))
            w = rolling.wheel
            wheel = self.rolling_wheel(links[w], rolling, (*path, "links", w))
            links = (*links[:w], wheel, *links[w + 1 :])
        return Arm(
            name=spec["name"],
            base=self.placement(base, (*path, "base")),
            links=links,
            tip=self.placement(spec.get("tip"), (*path, "tip")),
            line=self.doc.line((*path, "name")),
            base_body=base.get("body", ""),
            rolling=rolling,
        )


class _LoadBuilder(_Values):
    """Common loads with their grasps."""

    def load(self, spec: Mapping[str, Any], path: tuple[Any, ...]) -> Load:
        """Return one common load with its grasps."""
        grasps = tuple(
            Grasp(
                arm=g["arm"],
                position=self.vec3(g.get("position"), (*path, "grasps", i, "position")),
                rpy=self.vec3(g.get("rpy"), (*path, "grasps", i, "rpy")),
                line=self.doc.line((*path, "grasps", i)),
                kind=g.get("type", "rigid"),
                share=float(g.get("share", 0.0)),
            )
            for i, g in enumerate(spec["grasps"])
        )
        if not any("share" in g for g in spec["grasps"]):  # the first grasp carries it all
            grasps = (replace(grasps[0], share=1.0), *grasps[1:])
        return Load(
            name=spec["name"],
            mass=self.scalar(spec["mass"], (*path, "mass")),
            com=self.vec3(spec.get("com"), (*path, "com")),
            inertia=self.inertia(spec.get("inertia"), (*path, "inertia")),
            grasps=grasps,
            line=self.doc.line((*path, "name")),
        )


class _ForceBuilder(_Values):
    """Force elements: springs, dampers and forces between attachment points."""

    def attachment(self, spec: Mapping[str, Any] | None, path: tuple[Any, ...]) -> Attachment:
        """Return a point on a body (or the world)."""
        spec = spec or {}
        return Attachment(spec.get("body", ""), self.vec3(spec.get("point"), (*path, "point")))

    def force(self, spec: Mapping[str, Any], path: tuple[Any, ...]) -> ForceElement:
        """Return one force element, checking which keys its type takes."""
        kind = spec["type"]
        takes = {
            "spring": {"from", "to", "stiffness", "cubic_stiffness", "free_length"},
            "damper": {"from", "to", "damping"},
            "spring_damper": {
                "from",
                "to",
                "stiffness",
                "cubic_stiffness",
                "free_length",
                "damping",
            },
            "force": {"at", "direction", "frame", "magnitude", "input"},
        }[kind] | {"name", "type"}
        for key in spec:
            if key not in takes:
                raise self.doc.error(
                    (*path, key),
                    f"a {kind} element takes no {key!r}",
                    f"its keys are: {', '.join(sorted(takes))}",
                )
        if kind == "force":
            if "direction" not in spec:
                raise self.doc.error(path, "a force without a direction", "add direction")
            if ("magnitude" in spec) == bool(spec.get("input", False)):
                raise self.doc.error(
                    path,
                    "a force needs either a magnitude or input: true",
                    "give exactly one of them",
                )
            ends: tuple[Attachment, ...] = (self.attachment(spec.get("at"), (*path, "at")),)
        else:
            if "from" not in spec or "to" not in spec:
                raise self.doc.error(path, f"a {kind} needs both ends", "add from: and to:")
            ends = (
                self.attachment(spec["from"], (*path, "from")),
                self.attachment(spec["to"], (*path, "to")),
            )
        zero = 0.0
        return ForceElement(
            name=spec["name"],
            kind=kind,
            ends=ends,
            stiffness=self.scalar(spec.get("stiffness", zero), (*path, "stiffness")),
            cubic_stiffness=self.scalar(
                spec.get("cubic_stiffness", zero), (*path, "cubic_stiffness")
            ),
            free_length=self.scalar(spec.get("free_length", zero), (*path, "free_length")),
            damping=self.scalar(spec.get("damping", zero), (*path, "damping")),
            direction=self.vec3(spec.get("direction"), (*path, "direction")),
            frame=spec.get("frame", "body"),
            magnitude=self.scalar(spec.get("magnitude", zero), (*path, "magnitude")),
            is_input=bool(spec.get("input", False)),
            line=self.doc.line((*path, "name")),
        )


class _Builder(_ArmBuilder, _LoadBuilder, _ForceBuilder):
    """Turns schema-valid plain data into the frozen dataclasses, checking meaning."""


def _parameters(data: Mapping[str, Any], doc: _Located) -> tuple[Parameter, ...]:
    out = []
    for name, spec in (data.get("parameters") or {}).items():
        path = ("parameters", name)
        if name in RESERVED_NAMES:
            raise doc.error(
                path,
                f"parameter name {name!r} is reserved",
                "choose another name; function names, pi and Python keywords are taken",
            )
        spec = spec if isinstance(spec, dict) else {"value": spec}
        value = spec["value"]
        if isinstance(value, bool) or not math.isfinite(float(value)):
            raise doc.error(path, f"parameter {name!r} has no finite value", "write a number")
        out.append(Parameter(name, float(value), spec.get("unit", ""), spec.get("description", "")))
    return tuple(out)
