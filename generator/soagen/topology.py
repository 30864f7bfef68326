"""Stage 1: parse and validate a topology file into a frozen :class:`Topology`.

Every problem is reported as one :class:`TopologyError` whose text reads
``file:line: what is wrong (how to fix)``; the CLI prints it and exits with status 2.
Structure is checked against :data:`soagen.schema.SCHEMA`; meaning (names, references,
physical plausibility of masses and inertias at the parameters' default values) here.

Frames (README §Notation): each link k has its frame O_k at its joint. ``offset`` is
l_{k-1,k} from O_{k-1} to the joint frame, in O_{k-1} axes, ``rpy`` the fixed rotation of
the joint frame in O_{k-1}; at zero joint position the link frame is the joint frame.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import yaml

from soagen.expressions import FUNCTIONS, CONSTANTS, Expr, ExpressionError, Scalar
from soagen.expressions import evaluate_float, parse_expression
from soagen.schema import SCHEMA

Vec3 = tuple[Scalar, Scalar, Scalar]
ZERO3: Vec3 = (0.0, 0.0, 0.0)
DEFAULT_GRAVITY: Vec3 = (0.0, 0.0, -9.81)
JOINT_DOF: dict[str, int] = {"revolute": 1, "prismatic": 1, "spherical": 3, "fixed": 0}


class TopologyError(Exception):
    """A topology file that cannot be turned into a model; ``str()`` is the one-line report."""

    def __init__(self, file: str, line: int | None, problem: str, fix: str) -> None:
        self.file, self.line, self.problem, self.fix = file, line, problem, fix
        where = f"{file}:{line}" if line is not None else file
        super().__init__(f"{where}: {problem} ({fix})")


@dataclass(frozen=True)
class Joint:
    """Joint k between link k-1 and link k, located at O_k.

    ``axis`` is a unit vector in the joint frame (revolute: rotation axis, prismatic:
    sliding direction). A spherical joint is three rotations about the joint-frame axes
    named by ``sequence`` (intrinsic, q1 about the first). ``stiffness``, ``rest`` and
    ``damping`` hold one value per DOF.
    """

    name: str
    kind: str
    axis: tuple[float, float, float]
    sequence: str
    actuated: bool
    stiffness: tuple[Scalar, ...]
    rest: tuple[Scalar, ...]
    damping: tuple[Scalar, ...]
    line: int | None

    @property
    def nv(self) -> int:
        """Number of DOF (velocity coordinates) of the joint."""
        return JOINT_DOF[self.kind]

    @property
    def dof_names(self) -> tuple[str, ...]:
        """Names of the joint's coordinates, e.g. ``('j1',)`` or ``('s_1','s_2','s_3')``."""
        if self.nv == 1:
            return (self.name,)
        return tuple(f"{self.name}_{i + 1}" for i in range(self.nv))


@dataclass(frozen=True)
class Inertia:
    """Rotational inertia about the centre of mass in link axes (kg m^2)."""

    ixx: Scalar
    iyy: Scalar
    izz: Scalar
    ixy: Scalar = 0.0
    ixz: Scalar = 0.0
    iyz: Scalar = 0.0

    def rows(self) -> tuple[Vec3, Vec3, Vec3]:
        """The symmetric 3x3 tensor as rows."""
        return (
            (self.ixx, self.ixy, self.ixz),
            (self.ixy, self.iyy, self.iyz),
            (self.ixz, self.iyz, self.izz),
        )


@dataclass(frozen=True)
class Link:
    """Link k: its joint, its placement l_{k-1,k} in the parent, and its mass properties."""

    name: str
    joint: Joint
    offset: Vec3
    rpy: Vec3
    mass: Scalar
    com: Vec3
    inertia: Inertia
    line: int | None


@dataclass(frozen=True)
class Placement:
    """A fixed frame: origin ``position`` and roll-pitch-yaw ``rpy`` in a parent frame."""

    position: Vec3 = ZERO3
    rpy: Vec3 = ZERO3


@dataclass(frozen=True)
class Arm:
    """A serial manipulator: base frame in the world, links base to tip, tip frame."""

    name: str
    base: Placement
    links: tuple[Link, ...]
    tip: Placement
    line: int | None

    @property
    def nv(self) -> int:
        """Number of joint DOF of the arm."""
        return sum(link.joint.nv for link in self.links)


@dataclass(frozen=True)
class Parameter:
    """A named model parameter; it becomes an entry of the input ``p``."""

    name: str
    default: float
    unit: str
    description: str


@dataclass(frozen=True)
class Topology:
    """A validated model description (the "Model" of the model/data split)."""

    name: str
    description: str
    source: str
    sha256: str
    gravity: Vec3
    parameters: tuple[Parameter, ...]
    arms: tuple[Arm, ...]

    @property
    def nv(self) -> int:
        """Total number of joint DOF."""
        return sum(arm.nv for arm in self.arms)

    @property
    def joints(self) -> tuple[Joint, ...]:
        """All joints, arm by arm, base to tip (the order of q)."""
        return tuple(link.joint for arm in self.arms for link in arm.links)

    @property
    def dof_names(self) -> tuple[str, ...]:
        """Name of every entry of q, in order."""
        return tuple(n for joint in self.joints for n in joint.dof_names)

    @property
    def actuated_dofs(self) -> tuple[int, ...]:
        """Indices into q of the actuated DOF (the order of tau)."""
        out: list[int] = []
        k = 0
        for joint in self.joints:
            if joint.actuated:
                out.extend(range(k, k + joint.nv))
            k += joint.nv
        return tuple(out)

    @property
    def parameter_defaults(self) -> dict[str, float]:
        """Parameter name -> default value."""
        return {p.name: p.default for p in self.parameters}


# --------------------------------------------------------------------------- YAML with lines


class _Located:
    """Plain data converted from a YAML node tree, with the line of every path."""

    def __init__(self, file: str) -> None:
        self.file = file
        self.lines: dict[tuple[Any, ...], int] = {}

    def line(self, path: Sequence[Any]) -> int | None:
        """Line of ``path``, or of its nearest ancestor that has one."""
        path = tuple(path)
        while path not in self.lines and path:
            path = path[:-1]
        return self.lines.get(path)

    def error(self, path: Sequence[Any], problem: str, fix: str) -> TopologyError:
        return TopologyError(self.file, self.line(path), problem, fix)

    def convert(self, node: yaml.Node, path: tuple[Any, ...], stack: frozenset[int]) -> Any:
        self.lines.setdefault(path, node.start_mark.line + 1)
        if id(node) in stack:
            raise self.error(path, "a YAML alias refers to itself", "remove the cyclic alias")
        inner = stack | {id(node)}
        if isinstance(node, yaml.MappingNode):
            out: dict[str, Any] = {}
            for key_node, value_node in node.value:
                key = self.convert(key_node, path, inner)
                if not isinstance(key, str):
                    raise self.error(path, f"key {key!r} is not a string", "quote the key")
                if key == "<<":
                    raise self.error(path, "YAML merge keys are not supported", "write keys out")
                if key in out:
                    raise TopologyError(
                        self.file,
                        key_node.start_mark.line + 1,
                        f"duplicate key {key!r}",
                        "keep one of them",
                    )
                self.lines[(*path, key)] = key_node.start_mark.line + 1
                out[key] = self.convert(value_node, (*path, key), inner)
            return out
        if isinstance(node, yaml.SequenceNode):
            return [self.convert(v, (*path, i), inner) for i, v in enumerate(node.value)]
        return yaml.SafeLoader("").construct_object(node)


def _load_yaml(text: str, file: str) -> tuple[Any, _Located]:
    located = _Located(file)
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        raise TopologyError(file, line, f"not valid YAML: {exc.problem}", "fix the syntax") from exc
    except yaml.YAMLError as exc:
        raise TopologyError(file, None, f"not valid YAML: {exc}", "fix the syntax") from exc
    if node is None:
        raise TopologyError(file, 1, "the file is empty", "start from examples/*.yaml")
    try:
        data = located.convert(node, (), frozenset())
    except yaml.constructor.ConstructorError as exc:
        line = exc.problem_mark.line + 1 if exc.problem_mark else None
        raise TopologyError(file, line, f"unsupported YAML: {exc.problem}", "use plain YAML") from exc
    return data, located


# --------------------------------------------------------------------------- structure


def _schema_error(err: jsonschema.ValidationError, doc: _Located) -> TopologyError:
    path = tuple(err.absolute_path)
    where = ".".join(str(p) for p in path) or "top level"
    if err.validator == "additionalProperties":
        allowed = sorted(err.schema.get("properties", {}))
        extra = sorted(set(err.instance) - set(allowed)) if isinstance(err.instance, dict) else []
        key = extra[0] if extra else "?"
        return doc.error(
            (*path, key), f"unknown key {key!r} in {where}", f"allowed keys: {', '.join(allowed)}"
        )
    if err.validator == "required":
        return doc.error(path, f"{where}: {err.message}", "add the missing key")
    if err.validator == "enum":
        options = ", ".join(str(o) for o in err.validator_value)
        return doc.error(path, f"{where}: {err.instance!r} is not allowed", f"use one of: {options}")
    if err.validator == "pattern" and isinstance(err.instance, str):
        return doc.error(
            path,
            f"{where}: {err.instance!r} is not a valid name",
            "use letters, digits and _, not starting with a digit"
            if "A-Za-z" in err.validator_value
            else f"it must match {err.validator_value}",
        )
    if err.validator in ("minItems", "maxItems"):
        return doc.error(path, f"{where}: wrong number of entries", err.message)
    if err.validator == "type":
        expected = err.validator_value
        expected = " or ".join(expected) if isinstance(expected, list) else expected
        return doc.error(
            path, f"{where}: expected {expected}, got {type(err.instance).__name__}", "fix the value"
        )
    return doc.error(path, f"{where}: {err.message}", "see docs/topology.md")


def _check_structure(data: Any, doc: _Located) -> None:
    validator = jsonschema.Draft202012Validator(SCHEMA)
    errors = list(validator.iter_errors(data))
    if errors:
        best = jsonschema.exceptions.best_match(errors)
        leaf = best
        while leaf.context:  # descend into oneOf to the most specific explanation
            leaf = jsonschema.exceptions.best_match(leaf.context)
        raise _schema_error(leaf, doc)


# --------------------------------------------------------------------------- meaning


class _Builder:
    """Turns schema-valid plain data into the frozen dataclasses, checking meaning."""

    def __init__(self, doc: _Located, parameter_names: set[str]) -> None:
        self.doc = doc
        self.parameter_names = parameter_names

    def scalar(self, value: Any, path: tuple[Any, ...]) -> Scalar:
        if isinstance(value, bool):
            raise self.doc.error(path, f"expected a number, got {value!r}", "write a number")
        if isinstance(value, int | float):
            if not math.isfinite(value):
                raise self.doc.error(path, f"{value!r} is not a finite number", "write a number")
            return float(value)
        try:
            expr = parse_expression(str(value))
        except ExpressionError as exc:
            raise self.doc.error(path, str(exc), "write a number or an expression") from exc
        unknown = sorted(expr.names - self.parameter_names)
        if unknown:
            known = ", ".join(sorted(self.parameter_names)) or "none defined"
            raise self.doc.error(
                path, f"unknown parameter {unknown[0]!r}", f"define it under parameters ({known})"
            )
        return expr

    def vec3(self, value: Any, path: tuple[Any, ...], default: Vec3 = ZERO3) -> Vec3:
        if value is None:
            return default
        x, y, z = (self.scalar(v, (*path, i)) for i, v in enumerate(value))
        return (x, y, z)

    def per_dof(self, value: Any, nv: int, path: tuple[Any, ...]) -> tuple[Scalar, ...]:
        if value is None:
            return (0.0,) * nv
        if isinstance(value, list):
            if len(value) != nv:
                raise self.doc.error(
                    path, f"{len(value)} values for a {nv}-DOF joint", f"give {nv} values or one"
                )
            return tuple(self.scalar(v, (*path, i)) for i, v in enumerate(value))
        return (self.scalar(value, path),) * nv

    def placement(self, value: Mapping[str, Any] | None, path: tuple[Any, ...]) -> Placement:
        value = value or {}
        return Placement(
            self.vec3(value.get("position"), (*path, "position")),
            self.vec3(value.get("rpy"), (*path, "rpy")),
        )

    def joint(self, spec: Mapping[str, Any], link_name: str, path: tuple[Any, ...]) -> Joint:
        kind = spec["type"]
        nv = JOINT_DOF[kind]
        axis = (0.0, 0.0, 1.0)
        if kind in ("revolute", "prismatic"):
            if "axis" not in spec:
                raise self.doc.error(path, f"{kind} joint without an axis", "add axis: [x, y, z]")
            axis = self.unit_axis(spec["axis"], (*path, "axis"))
        elif "axis" in spec:
            raise self.doc.error(
                (*path, "axis"), f"a {kind} joint takes no axis", "remove the axis key"
            )
        if "sequence" in spec and kind != "spherical":
            raise self.doc.error(
                (*path, "sequence"), "only spherical joints take a sequence", "remove it"
            )
        sequence = spec.get("sequence", "zxy")
        if kind == "spherical" and (sequence[0] == sequence[1] or sequence[1] == sequence[2]):
            raise self.doc.error(
                (*path, "sequence"),
                f"sequence {sequence!r} repeats an axis in adjacent rotations",
                "use three axes with no neighbours equal, e.g. zxy",
            )
        if kind == "fixed":
            for key in ("actuated", "stiffness", "rest", "damping"):
                if key in spec:
                    raise self.doc.error(
                        (*path, key), f"a fixed joint has no DOF for {key!r}", "remove it"
                    )
        return Joint(
            name=spec.get("name", link_name),
            kind=kind,
            axis=axis,
            sequence=sequence,
            actuated=bool(spec.get("actuated", False)),
            stiffness=self.per_dof(spec.get("stiffness"), nv, (*path, "stiffness")),
            rest=self.per_dof(spec.get("rest"), nv, (*path, "rest")),
            damping=self.per_dof(spec.get("damping"), nv, (*path, "damping")),
            line=self.doc.line(path),
        )

    def unit_axis(self, value: list[float], path: tuple[Any, ...]) -> tuple[float, float, float]:
        v = np.asarray(value, dtype=float)
        norm = float(np.linalg.norm(v)) if np.all(np.isfinite(v)) else math.nan
        if not math.isfinite(norm) or norm < 1e-9 or norm > 1e12:
            raise self.doc.error(path, f"axis {value} has no direction", "give a nonzero vector")
        x, y, z = (float(c) for c in v / norm)
        return (x, y, z)

    def inertia(self, spec: Mapping[str, Any] | None, path: tuple[Any, ...]) -> Inertia:
        if spec is None:
            return Inertia(0.0, 0.0, 0.0)
        return Inertia(**{k: self.scalar(v, (*path, k)) for k, v in spec.items()})

    def link(self, spec: Mapping[str, Any], path: tuple[Any, ...]) -> Link:
        return Link(
            name=spec["name"],
            joint=self.joint(spec["joint"], spec["name"], (*path, "joint")),
            offset=self.vec3(spec.get("offset"), (*path, "offset")),
            rpy=self.vec3(spec.get("rpy"), (*path, "rpy")),
            mass=self.scalar(spec["mass"], (*path, "mass")),
            com=self.vec3(spec.get("com"), (*path, "com")),
            inertia=self.inertia(spec.get("inertia"), (*path, "inertia")),
            line=self.doc.line(path),
        )

    def arm(self, spec: Mapping[str, Any], path: tuple[Any, ...]) -> Arm:
        links = tuple(self.link(s, (*path, "links", i)) for i, s in enumerate(spec["links"]))
        return Arm(
            name=spec["name"],
            base=self.placement(spec.get("base"), (*path, "base")),
            links=links,
            tip=self.placement(spec.get("tip"), (*path, "tip")),
            line=self.doc.line(path),
        )


def _parameters(data: Mapping[str, Any], doc: _Located) -> tuple[Parameter, ...]:
    out = []
    for name, spec in (data.get("parameters") or {}).items():
        path = ("parameters", name)
        if name in FUNCTIONS or name in CONSTANTS:
            raise doc.error(path, f"parameter name {name!r} is reserved", "choose another name")
        spec = spec if isinstance(spec, dict) else {"value": spec}
        value = spec["value"]
        if isinstance(value, bool) or not math.isfinite(float(value)):
            raise doc.error(path, f"parameter {name!r} has no finite value", "write a number")
        out.append(
            Parameter(name, float(value), spec.get("unit", ""), spec.get("description", ""))
        )
    return tuple(out)


def _iter_named(topology: Topology) -> Iterator[tuple[str, str, int | None]]:
    for i, arm in enumerate(topology.arms):
        yield "arm", arm.name, arm.line
        for link in arm.links:
            yield "link", link.name, link.line
            yield "joint", link.joint.name, link.joint.line
        del i


def _check_unique_names(topology: Topology, doc: _Located) -> None:
    seen: dict[tuple[str, str], int | None] = {}
    for kind, name, line in _iter_named(topology):
        if (kind, name) in seen:
            raise TopologyError(
                doc.file, line, f"duplicate {kind} name {name!r}", "give every one its own name"
            )
        seen[(kind, name)] = line
    dof_names = topology.dof_names
    for i, name in enumerate(dof_names):
        if name in dof_names[:i]:
            raise doc.error((), f"two coordinates are both named {name!r}", "rename a joint")


def _check_finite(value: float, doc: _Located, path: tuple[Any, ...], what: str) -> None:
    if not math.isfinite(value) or abs(value) > 1e12:
        raise doc.error(path, f"{what} evaluates to {value!r}", "use a physical value")


def _eval_or_fail(value: Scalar, env: dict[str, float], doc: _Located, path: tuple[Any, ...]) -> float:
    try:
        result = evaluate_float(value, env)
    except (ArithmeticError, ValueError, OverflowError) as exc:
        raise doc.error(path, f"cannot evaluate: {exc}", "check the expression") from exc
    _check_finite(result, doc, path, "value")
    return result


def _check_mass_properties(topology: Topology, doc: _Located) -> None:
    """Masses >= 0; inertia symmetric positive semidefinite and obeying triangle inequality."""
    env = topology.parameter_defaults
    for a, arm in enumerate(topology.arms):
        for k, link in enumerate(arm.links):
            path = ("arms", a, "links", k)
            mass = _eval_or_fail(link.mass, env, doc, (*path, "mass"))
            if mass < 0:
                raise doc.error((*path, "mass"), f"negative mass {mass} kg", "use a mass >= 0")
            for c, v in enumerate((*link.offset, *link.rpy, *link.com)):
                _eval_or_fail(v, env, doc, path)
                del c
            rows = [[_eval_or_fail(v, env, doc, (*path, "inertia")) for v in r]
                    for r in link.inertia.rows()]
            moments = np.linalg.eigvalsh(np.array(rows))
            scale = max(1.0, float(np.abs(moments).max()))
            if moments.min() < -1e-12 * scale:
                raise doc.error(
                    (*path, "inertia"),
                    f"inertia of link {link.name!r} is not positive semidefinite "
                    f"(principal moments {np.round(moments, 6).tolist()})",
                    "check the signs of the products of inertia",
                )
            p1, p2, p3 = moments
            if p1 + p2 < p3 - 1e-9 * scale:
                raise doc.error(
                    (*path, "inertia"),
                    f"inertia of link {link.name!r} violates the triangle inequality "
                    f"(principal moments {np.round(moments, 6).tolist()})",
                    "no physical body has one moment larger than the sum of the other two",
                )
            if mass == 0 and moments.max() > 0:
                raise doc.error(
                    (*path, "inertia"), f"link {link.name!r} has inertia but no mass",
                    "give it a mass or remove the inertia",
                )
            for v in (*link.joint.stiffness, *link.joint.damping, *link.joint.rest):
                _eval_or_fail(v, env, doc, (*path, "joint"))
            for i, v in enumerate(link.joint.stiffness + link.joint.damping):
                if _eval_or_fail(v, env, doc, (*path, "joint")) < 0:
                    raise doc.error(
                        (*path, "joint"), f"joint {link.joint.name!r} has a negative spring "
                        "or damper rate", "use rates >= 0",
                    )
                del i
        for v in (*arm.base.position, *arm.base.rpy, *arm.tip.position, *arm.tip.rpy):
            _eval_or_fail(v, env, doc, ("arms", a))
    if sum(_eval_or_fail(lk.mass, env, doc, ()) for arm in topology.arms for lk in arm.links) == 0:
        raise doc.error(("arms",), "every link is massless", "give the links their masses")
    for g in topology.gravity:
        _eval_or_fail(g, env, doc, ("gravity",))


def parse_topology(text: str, file: str = "<string>") -> Topology:
    """Parse and validate topology YAML ``text``; ``file`` names it in error messages."""
    data, doc = _load_yaml(text, file)
    _check_structure(data, doc)
    parameters = _parameters(data, doc)
    names = {p.name for p in parameters}
    builder = _Builder(doc, names)
    topology = Topology(
        name=data["name"],
        description=data.get("description", ""),
        source=file,
        sha256=hashlib.sha256(text.encode("utf-8")).hexdigest(),
        gravity=builder.vec3(data.get("gravity"), ("gravity",), DEFAULT_GRAVITY),
        parameters=parameters,
        arms=tuple(builder.arm(s, ("arms", i)) for i, s in enumerate(data["arms"])),
    )
    _check_unique_names(topology, doc)
    _check_mass_properties(topology, doc)
    return topology


def load_topology(path: str | Path) -> Topology:
    """Read, parse and validate the topology file at ``path``."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise TopologyError(str(path), None, "no such file", "check the path") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise TopologyError(str(path), None, f"cannot read: {exc}", "give a UTF-8 YAML file") from exc
    return parse_topology(text, str(path))


__all__ = [
    "Arm",
    "Expr",
    "Inertia",
    "Joint",
    "Link",
    "Parameter",
    "Placement",
    "Topology",
    "TopologyError",
    "load_topology",
    "parse_topology",
]
