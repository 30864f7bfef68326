"""Stage 1: parse and validate a topology file into a frozen :class:`Topology`.

Every problem is reported as one :class:`TopologyError` whose text reads
``file:line: what is wrong (how to fix)``; the CLI prints it and exits with status 2.
YAML is read node by node so that every value keeps its line; structure is checked
against :data:`soagen.model.schema.SCHEMA`; meaning (names, references, physical plausibility of
masses and inertias at the parameters' default values) here. docs/topology.md is the
reference of the format.

Frames (README §Notation): each link k has its frame O_k at its joint. ``offset`` is
l_{k-1,k} from O_{k-1} to the joint frame, in O_{k-1} axes, ``rpy`` the fixed rotation of
the joint frame in O_{k-1}; at zero joint position the link frame is the joint frame.
"""

from __future__ import annotations

import difflib
import hashlib
import keyword
import math
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import yaml

from soagen.model.expressions import (
    CONSTANTS,
    FUNCTIONS,
    MATH_FUNCTIONS,
    Expr,
    ExpressionError,
    Scalar,
    evaluate_float,
    parse_expression,
    show,
    value_and_gradient,
)
from soagen.model.schema import SCHEMA

Vec3 = tuple[Scalar, Scalar, Scalar]
ZERO3: Vec3 = (0.0, 0.0, 0.0)
DEFAULT_GRAVITY: Vec3 = (0.0, 0.0, -9.81)
JOINT_DOF: dict[str, int] = {
    "revolute": 1,
    "prismatic": 1,
    "spherical": 3,
    "fixed": 0,
    "pseudo": 1,
    "rolling": 3,
}
ROLLING_ANGLES = ("heading", "camber", "spin")
"""The rolling contact's three angles (its spherical joint's sequence zxy)."""
TERRAIN_COORDINATES = frozenset({"x", "y"})
"""The names a rolling base's terrain h(x, y) uses for the contact's ground position."""
OUTPUT_NAMES_HELP = (
    "a coordinate (model.json names.q), a rate <joint>_d or a rolling contact's force "
    "<arm>_longitudinal, <arm>_lateral, <arm>_normal"
)
"""What a derived output may use besides parameters (for error messages)."""
MAX_NESTING = 16
"""Deepest nesting of YAML lists and mappings accepted (a topology file needs 7)."""
MAX_VALUES = 100_000
"""Most YAML values accepted after expanding aliases (guards against alias bombs)."""
MAX_MAGNITUDE = 1e12
"""Largest magnitude of any length, mass, inertia, rate or angle at the default values."""
NAME_PATTERN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
RESERVED_NAMES: frozenset[str] = frozenset((*FUNCTIONS, *CONSTANTS, *keyword.kwlist))
"""Names a parameter may not have: expression functions, constants and Python keywords."""

_MAP_TAG = "tag:yaml.org,2002:map"
_SEQ_TAG = "tag:yaml.org,2002:seq"
_MERGE_TAG = "tag:yaml.org,2002:merge"
_EXPECTED = {
    "object": "a mapping (key: value)",
    "array": "a list [...]",
    "string": "a string",
    "number": "a number",
    "boolean": "true or false",
    "null": "nothing",
}


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2's floats: ``1e-3``, ``-.00227``, ``+.5``, ``1.``.

    YAML 1.1 (PyYAML) needs a dot and a signed exponent (``1.0e-3``) for a float, reads
    ``1e-3`` as a string and ``-.5`` too (its leading-dot form has no sign); YAML 1.2 and
    JSON read them as numbers, as users expect. Shared by the scenario loader.
    """


YAML12_FLOAT = re.compile(
    r"""^(?:[-+]?(?:[0-9][0-9_]*\.[0-9_]*|\.[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)?
        |[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
    re.VERBOSE,
)
"""YAML 1.2 core schema floats (with YAML 1.1's digit separators ``_`` kept)."""

_Loader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:float"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", YAML12_FLOAT, list("-+0123456789."))
for _first in list("-+0123456789."):  # floats before ints, as in PyYAML's own order
    _Loader.yaml_implicit_resolvers[_first].sort(key=lambda r: r[0] != "tag:yaml.org,2002:float")


def _one_line(text: str) -> str:
    """``text`` with newlines and other unprintable characters written as escapes."""
    return "".join(ch if ch.isprintable() else ascii(ch)[1:-1] for ch in text)


class TopologyError(Exception):
    """A topology file that cannot be turned into a model; ``str()`` is the one-line report.

    The text is ``file:line: problem (fix)``, or ``file: problem (fix)`` when no line
    applies (e.g. the file cannot be read); it never contains a newline.
    """

    def __init__(self, file: str, line: int | None, problem: str, fix: str) -> None:
        self.file, self.line = _one_line(str(file)), line
        self.problem, self.fix = _one_line(problem), _one_line(fix)
        where = f"{self.file}:{line}" if line is not None else self.file
        super().__init__(f"{where}: {self.problem} ({self.fix})")


@dataclass(frozen=True)
class Joint:
    """Joint k between link k-1 and link k, located at O_k.

    ``axis`` is a unit vector in the joint frame (revolute: rotation axis, prismatic:
    sliding direction). A spherical joint is three rotations about the joint-frame axes
    named by ``sequence`` (intrinsic, q1 about the first). ``stiffness``, ``rest`` and
    ``damping`` hold one value per DOF. A pseudo joint (paper 000 §III-B) is a revolute
    or prismatic (``motion``) joint held at zero: not a state, its torque an output.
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
    motion: str = "revolute"
    torque: tuple[Scalar, ...] = ()
    """Constant applied torque (N m) or force (N) per DOF (the parser gives one per DOF)."""
    radius: Scalar = 0.0
    """Rolling contacts only: the wheel radius (m), contact point to wheel centre."""
    unilateral: bool = False
    """The spring and damper push only, and only while q < rest (a contact: a tire's
    normal compliance that lets the wheel lift off)."""

    @property
    def nv(self) -> int:
        """Number of DOF (velocity coordinates) of the joint."""
        return JOINT_DOF[self.kind]

    @property
    def dof_names(self) -> tuple[str, ...]:
        """Names of the joint's coordinates, e.g. ``('j1',)`` or ``('s_1','s_2','s_3')``."""
        if self.nv == 1:
            return (self.name,)
        if self.kind == "rolling":
            return tuple(f"{self.name}_{a}" for a in ROLLING_ANGLES)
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
        """Return the symmetric 3x3 tensor as rows."""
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
class Rolling:
    """A rolling base: a wheel of the arm rolls without slip on a plane.

    The plane is z = ``ground`` (world). The wheel's joint (kind ``rolling``) pivots about
    the wheel's material point at the contact, whose velocity is that of the wheel's
    parent: the ground itself (V_b- = 0) when the wheel is the arm's first link, else the
    tire links before it (prismatic, their frames at the contact, parallel to the world:
    the tire's compliance). The contact point's ground position (x, y) is part of q.

    ``terrain`` h(x, y) (m, over parameters and the contact's x, y) is the paper's
    terrain platform: it lifts the ground end of the ``tire`` joint's spring and damper
    by h under the contact. ``resistance`` f_r is a rolling-resistance torque
    f_r N r s / sqrt(s^2 + s_0^2) opposing the spin s, N the tire's normal force,
    s_0 = ``resistance_speed`` (rad/s) smoothing the sign.
    """

    radius: Scalar
    ground: Scalar
    line: int | None
    wheel: int = 0
    """Index in the arm's links of the wheel (the links before it are the tire's)."""
    terrain: Scalar | None = None
    tire: str = ""
    """The tire joint (prismatic along world z, before the wheel) the terrain moves."""
    resistance: Scalar = 0.0
    resistance_speed: Scalar = 0.1


@dataclass(frozen=True)
class Arm:
    """A serial manipulator: base frame in the world, links base to tip, tip frame."""

    name: str
    base: Placement
    links: tuple[Link, ...]
    tip: Placement
    line: int | None
    base_body: str = ""
    """A link of an earlier arm that carries this arm's base ("" for the world)."""
    rolling: Rolling | None = None
    """Set when the base is a rolling contact on the ground (then ``base`` is unused)."""

    @property
    def contact_names(self) -> tuple[str, ...]:
        """Names of the contact point's ground coordinates (empty unless rolling)."""
        return (f"{self.name}_contact_x", f"{self.name}_contact_y") if self.rolling else ()

    @property
    def nv(self) -> int:
        """Number of joint DOF of the arm."""
        return sum(link.joint.nv for link in self.links)


@dataclass(frozen=True)
class Grasp:
    """Arm ``arm``'s tip frame T welded to a load at ``position``/``rpy`` in the load frame L."""

    arm: str
    position: Vec3
    rpy: Vec3
    line: int | None
    kind: str = "rigid"
    """rigid (6 constraints), ball (3), revolute (5: hinge about the grasp frame's z)."""
    share: float = 0.0
    """Fraction of the load's inertia this tip carries in the tree (rigid grasps)."""


@dataclass(frozen=True)
class Load:
    """A common load: a rigid body (frame L) held by the tips of its grasps' arms.

    ``com`` is the centre of mass in L, ``inertia`` about it in L axes. Its pose follows
    from its first grasp; every further grasp closes a kinematic loop (6 constraints).
    """

    name: str
    mass: Scalar
    com: Vec3
    inertia: Inertia
    grasps: tuple[Grasp, ...]
    line: int | None


@dataclass(frozen=True)
class Attachment:
    """A point fixed in ``body`` (a link or load; "" for the world), in that body's frame."""

    body: str
    point: Vec3


@dataclass(frozen=True)
class ForceElement:
    """A spring/damper between two points, or a force at one point.

    Spring-damper: tension k d + k3 d^3 + c d_dot along the line from ``ends[0]`` to
    ``ends[1]``, d = length - free_length. Force: ``magnitude`` (or an input) along the
    unit ``direction`` (``frame``: body or world axes) at ``ends[0]``.
    """

    name: str
    kind: str
    ends: tuple[Attachment, ...]
    stiffness: Scalar
    cubic_stiffness: Scalar
    free_length: Scalar
    damping: Scalar
    direction: Vec3
    frame: str
    magnitude: Scalar
    is_input: bool
    line: int | None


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
    loads: tuple[Load, ...] = ()
    independent: tuple[str, ...] = ()
    forces: tuple[ForceElement, ...] = ()
    """Requested independent coordinates of a closed chain (empty: chosen automatically)."""
    outputs: tuple[tuple[str, Scalar], ...] = ()
    """Derived outputs: name and expression over parameters, coordinates, rates and the
    rolling contacts' forces (:attr:`output_variables`), in file order."""

    @property
    def nv(self) -> int:
        """Total number of joint DOF."""
        return sum(arm.nv for arm in self.arms)

    @property
    def contact_force_names(self) -> tuple[str, ...]:
        """``<arm>_longitudinal``, ``_lateral``, ``_normal`` of every rolling arm (N)."""
        parts = ("longitudinal", "lateral", "normal")
        return tuple(f"{arm.name}_{c}" for arm in self.arms if arm.rolling for c in parts)

    @property
    def output_variables(self) -> tuple[str, ...]:
        """Names a derived output may use besides parameters: q, qd (``_d``), contact forces."""
        rates = tuple(f"{n}_d" for n in self.state_names)
        return self.position_names + rates + self.contact_force_names

    @property
    def joints(self) -> tuple[Joint, ...]:
        """All joints, arm by arm, base to tip (the order of q)."""
        return tuple(link.joint for arm in self.arms for link in arm.links)

    @property
    def dof_names(self) -> tuple[str, ...]:
        """Name of every entry of q, in order."""
        return tuple(n for joint in self.joints for n in joint.dof_names)

    @property
    def pseudo_dofs(self) -> tuple[int, ...]:
        """Indices into the tree coordinates of the pseudo joints (held at zero)."""
        out, k = [], 0
        for joint in self.joints:
            if joint.kind == "pseudo":
                out.append(k)
            k += joint.nv
        return tuple(out)

    @property
    def state_dofs(self) -> tuple[int, ...]:
        """Indices into the tree coordinates of the real joints: the entries of q."""
        pseudo = set(self.pseudo_dofs)
        return tuple(k for k in range(self.nv) if k not in pseudo)

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the entries of q (real joints only)."""
        return tuple(self.dof_names[k] for k in self.state_dofs)

    @property
    def closed(self) -> bool:
        """Whether the model has constraint rows: loads (loops) or pseudo joints (locks)."""
        return bool(self.loads or self.pseudo_dofs)

    @property
    def contact_names(self) -> tuple[str, ...]:
        """Names of the rolling contacts' ground coordinates, arm by arm (x, y each)."""
        return tuple(n for arm in self.arms for n in arm.contact_names)

    @property
    def position_names(self) -> tuple[str, ...]:
        """Names of the entries of q: the real joints, then the rolling contacts' (x, y).

        The contact coordinates have no velocity of their own: q_dot = [qd; N_c(q) qd].
        """
        return self.state_names + self.contact_names

    @property
    def actuated_dofs(self) -> tuple[int, ...]:
        """Indices into the tree coordinates of the actuated DOF (the order of tau)."""
        out: list[int] = []
        k = 0
        for joint in self.joints:
            if joint.actuated:
                out.extend(range(k, k + joint.nv))
            k += joint.nv
        return tuple(out)

    def pseudo_joints_welded(self) -> Topology:
        """The same mechanism with every pseudo joint a fixed joint (they are held at zero).

        Its coordinates are exactly q (the real joints); the numeric references use it.
        """
        if not self.pseudo_dofs:
            return self
        arms = tuple(
            replace(
                arm,
                links=tuple(
                    replace(
                        link,
                        joint=replace(
                            link.joint, kind="fixed", stiffness=(), rest=(), damping=(), torque=()
                        ),
                    )
                    if link.joint.kind == "pseudo"
                    else link
                    for link in arm.links
                ),
            )
            for arm in self.arms
        )
        return replace(self, arms=arms)

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the entries of tau: actuated joint DOF, then input forces."""
        joints = tuple(f"tau_{self.dof_names[i]}" for i in self.actuated_dofs)
        return joints + tuple(f"u_{f.name}" for f in self.forces if f.is_input)

    @property
    def parameter_defaults(self) -> dict[str, float]:
        """Parameter name -> default value."""
        return {p.name: p.default for p in self.parameters}


# --------------------------------------------------------------------------- YAML with lines


def _kind_of(value: Any) -> str:
    """How a YAML value reads in a message: ``a mapping``, ``the number 3``, ..."""
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, int | float):
        return f"the number {show(repr(value), 24)[1:-1]}"
    if isinstance(value, str):
        return f"the string {show(value)}"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, bytes):
        return "binary data"
    return f"a {type(value).__name__}"


def _where(path: Sequence[Any]) -> str:
    """Format a document path as ``arms[0].links[1].joint``."""
    out = ""
    for p in path:
        part = str(p) if len(str(p)) <= 40 else str(p)[:37] + "..."
        out += f"[{p}]" if isinstance(p, int) else (f".{part}" if out else part)
    return out or "the top level"


class _Located:
    """Plain data converted from a YAML node tree, with the line of every path."""

    def __init__(self, file: str) -> None:
        self.file = file
        self.lines: dict[tuple[Any, ...], int] = {}
        self.count = 0
        self._loader = _Loader("")

    def line(self, path: Sequence[Any]) -> int | None:
        """Line of ``path``, or of its nearest ancestor that has one."""
        path = tuple(path)
        while path not in self.lines and path:
            path = path[:-1]
        return self.lines.get(path)

    def error(self, path: Sequence[Any], problem: str, fix: str) -> TopologyError:
        """Return a :class:`TopologyError` at the line of ``path``."""
        return TopologyError(self.file, self.line(path), problem, fix)

    def at(self, node: yaml.Node, problem: str, fix: str) -> TopologyError:
        """Return a :class:`TopologyError` at the line where ``node`` starts."""
        return TopologyError(self.file, node.start_mark.line + 1, problem, fix)

    def convert(self, node: yaml.Node, path: tuple[Any, ...], stack: frozenset[int]) -> Any:
        """Plain Python data of ``node``; ``stack`` holds the ids of the enclosing nodes."""
        self.lines.setdefault(path, node.start_mark.line + 1)
        self.count += 1
        if self.count > MAX_VALUES:  # report it at the top-level key being expanded
            raise self.error(
                path[:1],
                f"the document holds more than {MAX_VALUES} values once aliases are expanded",
                "remove the YAML aliases (*name) that repeat large parts",
            )
        if id(node) in stack:
            raise self.error(path, "a YAML alias refers to itself", "remove the cyclic alias")
        if isinstance(node, yaml.ScalarNode):
            return self.scalar(node, path)
        if len(path) >= MAX_NESTING:
            raise self.error(
                path,
                f"lists and mappings nested more than {MAX_NESTING} deep",
                "check the brackets and aliases; a topology file nests 7 deep at most",
            )
        inner = stack | {id(node)}
        if isinstance(node, yaml.MappingNode):
            if node.tag != _MAP_TAG:
                raise self.at(node, f"unsupported YAML tag {show(node.tag)}", "remove the tag")
            out: dict[str, Any] = {}
            for key_node, value_node in node.value:
                out_key = self.key(key_node)
                if out_key in out:
                    raise self.at(key_node, f"duplicate key {show(out_key)}", "keep one of them")
                self.lines[(*path, out_key)] = key_node.start_mark.line + 1
                out[out_key] = self.convert(value_node, (*path, out_key), inner)
            return out
        if node.tag != _SEQ_TAG:
            raise self.at(node, f"unsupported YAML tag {show(node.tag)}", "remove the tag")
        return [self.convert(v, (*path, i), inner) for i, v in enumerate(node.value)]

    def key(self, node: yaml.Node) -> str:
        """Return the text of a mapping key, which must be a plain string."""
        if node.tag == _MERGE_TAG:
            raise self.at(node, "YAML merge keys (<<) are not supported", "write the keys out")
        if not isinstance(node, yaml.ScalarNode):
            raise self.at(node, "a list or mapping is used as a key", "keys must be plain names")
        key = self.scalar(node)
        if not isinstance(key, str):
            raise self.at(
                node,
                f"key {show(str(node.value))} is read as {_kind_of(key)}, not as a name",
                f'quote it ("{_one_line(str(node.value))}") or use another name',
            )
        return key

    def scalar(self, node: yaml.ScalarNode, path: tuple[Any, ...] = ()) -> Any:
        """Return the value of a YAML scalar; numbers must be finite and fit a float.

        ``path`` (where the value is) prefixes the problem, e.g. ``parameters.l: ``.
        """
        where = f"{_where(path)}: " if path else ""
        try:
            value = self._loader.construct_object(node)
        except (yaml.YAMLError, ValueError, OverflowError, TypeError) as exc:
            reason = getattr(exc, "problem", None) or str(exc).splitlines()[0]
            raise self.at(
                node,
                f"{where}cannot read the value {show(str(node.value))}: {reason}",
                "use plain YAML: numbers, strings, true/false, lists and mappings",
            ) from exc
        if isinstance(value, int | float) and not isinstance(value, bool):
            try:
                problem = "" if math.isfinite(float(value)) else "is not a finite number"
            except OverflowError:
                problem = "is too large for a number"
            if problem:
                raise self.at(
                    node,
                    f"{where}{show(str(node.value), 24)} {problem}",
                    f"write a finite number of magnitude at most {MAX_MAGNITUDE:g}",
                )
        return value


def load_yaml(text: str, file: str) -> tuple[Any, _Located]:
    """Plain data of YAML ``text`` (YAML 1.2 floats, limits, no tags) and its line index.

    Raises :class:`TopologyError` ``file:line: problem (fix)`` for what cannot be read.
    The scenario loader uses it too.
    """
    located = _Located(file)
    try:
        depth = 0  # the composer recurses per level: refuse absurd nesting before composing
        for event in yaml.parse(text, Loader=_Loader):
            if isinstance(event, yaml.CollectionStartEvent):
                depth += 1
                if depth > MAX_NESTING:
                    raise TopologyError(
                        file,
                        event.start_mark.line + 1,
                        f"lists and mappings nested more than {MAX_NESTING} deep",
                        "check the brackets; a topology file nests 7 deep at most",
                    )
            elif isinstance(event, yaml.CollectionEndEvent):
                depth -= 1
        node = yaml.compose(text, Loader=_Loader)
    except yaml.reader.ReaderError as exc:
        line = text.count("\n", 0, max(exc.position, 0)) + 1
        char = chr(exc.character) if isinstance(exc.character, int) else str(exc.character)
        raise TopologyError(
            file,
            line,
            f"not valid YAML: the character {char!a} is not allowed",
            "remove it, or write it as an escape in a double-quoted string",
        ) from exc
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        context = str(exc.context or "")
        if context and exc.context_mark is not None and exc.context_mark.line + 1 != line:
            context += f" (started on line {exc.context_mark.line + 1})"
        reason = ", ".join(s for s in (context, str(exc.problem or "")) if s) or "syntax error"
        raise TopologyError(
            file,
            line,
            f"not valid YAML: {reason}",
            "fix the YAML syntax: indentation, colons, brackets, quotes",
        ) from exc
    except yaml.YAMLError as exc:
        raise TopologyError(file, None, f"not valid YAML: {exc}", "fix the YAML syntax") from exc
    if node is None:
        raise TopologyError(file, 1, "the file is empty", "start from examples/*.yaml")
    return located.convert(node, (), frozenset()), located


# --------------------------------------------------------------------------- structure


def _expected(types: Any) -> str:
    names = types if isinstance(types, list) else [types]
    if sorted(names) == ["number", "string"]:
        return "a number or an expression such as 2*l"
    return " or ".join(_EXPECTED.get(n, n) for n in names)


def _schema_error(err: jsonschema.ValidationError, doc: _Located) -> TopologyError:
    """Return the TopologyError for one (leaf) schema violation."""
    path = tuple(err.absolute_path)
    where = _where(path)
    instance = err.instance
    if err.validator == "additionalProperties" and isinstance(instance, dict):
        allowed = sorted(err.schema.get("properties", {}))
        extra = sorted(set(instance) - set(allowed))
        key = extra[0] if extra else "?"
        close = difflib.get_close_matches(key, allowed, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        return doc.error(
            (*path, key),
            f"unknown key {show(key)} in {where}",
            f"{hint}allowed keys: {', '.join(allowed)}",
        )
    if err.validator == "required" and isinstance(instance, dict):
        missing = [k for k in err.validator_value if k not in instance] or ["?"]
        return doc.error(path, f"{where} has no {missing[0]!r}", f"add the key {missing[0]!r}")
    if err.validator == "enum":
        options = ", ".join(str(o) for o in err.validator_value)
        what = "joint type" if path and path[-1] == "type" else "value"
        return doc.error(
            path, f"{where}: unknown {what} {show(str(instance))}", f"use one of: {options}"
        )
    if err.validator == "pattern" and isinstance(instance, str):
        if "propertyNames" in err.absolute_schema_path:
            path, where = (*path, instance), "parameter name"
        if path and path[-1] == "sequence":
            return doc.error(
                path,
                f"{where}: {show(instance)} is not a rotation sequence",
                "use three of the letters x, y, z, e.g. zxy",
            )
        return doc.error(
            path,
            f"{where}: {show(instance)} is not a valid name",
            "use ASCII letters, digits and _, not starting with a digit",
        )
    if err.validator in ("minItems", "maxItems") and isinstance(instance, list):
        if err.validator_value == 3 and err.schema.get("maxItems") == 3:
            return doc.error(
                path, f"{where} has {len(instance)} values, not 3", "write a 3-vector [x, y, z]"
            )
        return doc.error(path, f"{where} is an empty list", "give at least one entry")
    if err.validator == "type":
        return doc.error(
            path,
            f"{where}: expected {_expected(err.validator_value)}, got {_kind_of(instance)}",
            "fix the value; see docs/topology.md",
        )
    return doc.error(path, f"{where}: {show(err.message, 80)}", "see docs/topology.md")


def _check_structure(data: Any, doc: _Located) -> None:
    validator = jsonschema.Draft202012Validator(SCHEMA)
    errors = list(validator.iter_errors(data))
    if not errors:
        return
    lines = [doc.line(tuple(e.absolute_path)) or 0 for e in errors]
    first = min(lines)  # the first problem in line order, explained as specifically as can be
    leaf = jsonschema.exceptions.best_match(
        [e for e, line in zip(errors, lines, strict=True) if line == first]
    )
    while leaf.context:  # descend into oneOf to the most specific explanation
        same_place = [e for e in leaf.context if e.absolute_path == leaf.absolute_path]
        if leaf.validator == "oneOf" and all(e.validator == "type" for e in same_place):
            types = [
                t
                for e in same_place
                for t in (
                    e.validator_value
                    if isinstance(e.validator_value, list)
                    else [e.validator_value]
                )
            ]
            if len(same_place) == len(leaf.context):  # every alternative has the wrong type
                expected = _expected(types) if len(types) > 1 else _expected(types[0])
                if "array" in types and "number" in types:
                    expected = "a number, an expression, or a list of them (one per DOF)"
                path = tuple(leaf.absolute_path)
                raise doc.error(
                    path,
                    f"{_where(path)}: expected {expected}, got {_kind_of(leaf.instance)}",
                    "fix the value; see docs/topology.md",
                )
        leaf = jsonschema.exceptions.best_match(leaf.context)
    raise _schema_error(leaf, doc)


def _check_names(data: Mapping[str, Any], doc: _Located) -> None:
    """Names must match :data:`NAME_PATTERN` in full (JSON Schema's ``$`` allows a newline)."""
    paths: list[tuple[Any, ...]] = [("name",)]
    paths += [("parameters", name) for name in data.get("parameters") or {}]
    for i, load in enumerate(data.get("loads", [])):
        paths.append(("loads", i, "name"))
        paths += [("loads", i, "grasps", j, "arm") for j in range(len(load["grasps"]))]
    for a, arm in enumerate(data["arms"]):
        paths.append(("arms", a, "name"))
        for k, link in enumerate(arm["links"]):
            paths += [("arms", a, "links", k, "name"), ("arms", a, "links", k, "joint", "name")]
            sequence = link["joint"].get("sequence")
            if sequence is not None and not re.fullmatch("[xyz]{3}", sequence):
                raise doc.error(
                    ("arms", a, "links", k, "joint", "sequence"),
                    f"{show(sequence)} is not a rotation sequence",
                    "use three of the letters x, y, z, e.g. zxy",
                )
    for path in paths:
        if path[0] == "parameters":
            name: Any = path[1]
        else:
            node: Any = data
            for p in path[:-1]:
                node = node[p]
            if path[-1] not in node:
                continue
            name = node[path[-1]]
        if not NAME_PATTERN.fullmatch(name):
            raise doc.error(
                path,
                f"{_where(path)}: {show(name)} is not a valid name",
                "use ASCII letters, digits and _, not starting with a digit",
            )


# --------------------------------------------------------------------------- meaning


class _Builder:
    """Turns schema-valid plain data into the frozen dataclasses, checking meaning."""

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
        return Rolling(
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
            ends = (self.attachment(spec.get("at"), (*path, "at")),)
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


def _iter_named(topology: Topology) -> Iterator[tuple[str, str, int | None]]:
    for arm in topology.arms:
        yield "arm", arm.name, arm.line
        for link in arm.links:
            yield "link", link.name, link.line
            yield "joint", link.joint.name, link.joint.line


def _check_unique_names(topology: Topology, doc: _Located) -> None:
    seen: dict[tuple[str, str], int | None] = {}
    for kind, name, line in _iter_named(topology):
        if (kind, name) in seen:
            first = seen[(kind, name)]
            raise TopologyError(
                doc.file,
                line,
                f"duplicate {kind} name {name!r}"
                + (f" (first used on line {first})" if first else ""),
                f"give every {kind} its own name",
            )
        seen[(kind, name)] = line
    owner: dict[str, Joint] = {}
    for joint in topology.joints:
        for name in joint.dof_names:
            if name in owner:
                raise TopologyError(
                    doc.file,
                    joint.line,
                    f"joints {owner[name].name!r} and {joint.name!r} both have a coordinate "
                    f"named {name!r}",
                    "rename one joint (a spherical joint s has coordinates s_1, s_2, s_3)",
                )
            owner[name] = joint


def _eval_or_fail(
    value: Scalar, env: Mapping[str, float], doc: _Located, path: tuple[Any, ...]
) -> float:
    """Value of ``value`` at the parameters' defaults; finite and at most MAX_MAGNITUDE."""
    try:
        result = evaluate_float(value, env)
    except ZeroDivisionError as exc:
        raise doc.error(
            path, f"{_where(path)} divides by zero at the default values", "check the expression"
        ) from exc
    except OverflowError as exc:
        raise doc.error(
            path, f"{_where(path)} overflows at the default values", "check the expression"
        ) from exc
    except (ArithmeticError, ValueError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise doc.error(
            path,
            f"{_where(path)} cannot be evaluated at the default values: {reason}",
            "check the expression, e.g. for sqrt of a negative number",
        ) from exc
    if not math.isfinite(result) or abs(result) > MAX_MAGNITUDE:
        raise doc.error(
            path,
            f"{_where(path)} evaluates to {result:g}",
            f"use a physical value of magnitude at most {MAX_MAGNITUDE:g}",
        )
    return result


def _check_inertia(
    what: str,
    inertia: Inertia,
    mass: float,
    env: Mapping[str, float],
    doc: _Located,
    path: tuple[Any, ...],
) -> None:
    """Inertia positive semidefinite, obeying the triangle inequality, zero without mass."""
    keys = (("ixx", "ixy", "ixz"), ("ixy", "iyy", "iyz"), ("ixz", "iyz", "izz"))
    rows = [
        [_eval_or_fail(v, env, doc, (*path, "inertia", n)) for v, n in zip(row, names, strict=True)]
        for row, names in zip(inertia.rows(), keys, strict=True)
    ]
    moments = np.linalg.eigvalsh(np.array(rows))
    scale = max(1.0, float(np.abs(moments).max()))
    shown = [float(f"{m:.6g}") for m in moments]
    if moments.min() < -1e-12 * scale:
        raise doc.error(
            (*path, "inertia"),
            f"inertia of {what} is not positive semidefinite (principal moments {shown})",
            "check the signs of the products of inertia ixy, ixz, iyz",
        )
    p1, p2, p3 = moments
    if p1 + p2 < p3 - 1e-9 * scale:
        raise doc.error(
            (*path, "inertia"),
            f"inertia of {what} violates the triangle inequality (principal moments {shown})",
            "no body has one principal moment larger than the sum of the other two",
        )
    if mass == 0 and moments.max() > 0:
        raise doc.error(
            (*path, "inertia"),
            f"{what} has inertia but no mass",
            "give it a mass or remove the inertia",
        )


def _check_link(
    link: Link, env: Mapping[str, float], doc: _Located, path: tuple[Any, ...]
) -> float:
    """Check one link's values at the defaults; return its mass."""
    mass = _eval_or_fail(link.mass, env, doc, (*path, "mass"))
    if mass < 0:
        raise doc.error((*path, "mass"), f"negative mass {mass:g} kg", "use a mass >= 0")
    for key, vec in (("offset", link.offset), ("rpy", link.rpy), ("com", link.com)):
        for i, v in enumerate(vec):
            _eval_or_fail(v, env, doc, (*path, key, i))
    _check_inertia(f"link {link.name!r}", link.inertia, mass, env, doc, path)
    joint = link.joint
    for key, rates in (("stiffness", joint.stiffness), ("damping", joint.damping)):
        for v in rates:
            if _eval_or_fail(v, env, doc, (*path, "joint", key)) < 0:
                raise doc.error(
                    (*path, "joint", key),
                    f"joint {joint.name!r} has a negative {key}",
                    "use rates >= 0 (a negative spring or damper adds energy)",
                )
    for v in joint.rest:
        _eval_or_fail(v, env, doc, (*path, "joint", "rest"))
    return mass


def _carried_mass(topology: Topology, masses: list[list[float]]) -> list[list[float]]:
    """Mass moved by each joint, at the parameters' defaults.

    Its link, the links after it, the shares of loads carried at the arm's tip and arms
    whose bases sit on those links.
    """
    env = topology.parameter_defaults
    tip_load = {a: 0.0 for a in range(len(topology.arms))}
    index = {arm.name: a for a, arm in enumerate(topology.arms)}
    for load in topology.loads:
        for grasp in load.grasps:
            tip_load[index[grasp.arm]] += grasp.share * max(0.0, evaluate_float(load.mass, env))
    carried = [[0.0] * len(arm.links) for arm in topology.arms]
    for a in reversed(range(len(topology.arms))):
        arm = topology.arms[a]
        total = tip_load[a]
        for k in reversed(range(len(arm.links))):
            riders = sum(
                carried[b][0]
                for b, other in enumerate(topology.arms)
                if other.base_body == arm.links[k].name
            )
            total += masses[a][k] + riders
            carried[a][k] = total
    return carried


def _check_mass_properties(topology: Topology, doc: _Located) -> None:
    """Check values at the parameter defaults.

    Masses >= 0; inertias positive semidefinite and obeying the triangle inequality;
    rates >= 0; every number finite and of physical size; every joint moves some mass.
    """
    env = topology.parameter_defaults
    masses: list[list[float]] = []
    for a, arm in enumerate(topology.arms):
        masses.append([])
        for k, link in enumerate(arm.links):
            masses[a].append(_check_link(link, env, doc, ("arms", a, "links", k)))
        if arm.rolling is not None:
            where = ("arms", a, "base", "rolling")
            _eval_or_fail(arm.rolling.ground, env, doc, (*where, "ground"))
            if _eval_or_fail(arm.rolling.radius, env, doc, (*where, "radius")) <= 0:
                raise doc.error(
                    (*where, "radius"), "a wheel radius must be positive", "give radius > 0"
                )
            if arm.rolling.terrain is not None:
                at_origin = {**env, "x": 0.0, "y": 0.0}
                _eval_or_fail(arm.rolling.terrain, at_origin, doc, (*where, "terrain"))
                try:  # its gradient is generated too: exponents must not depend on x, y
                    value_and_gradient(arm.rolling.terrain, env, {"x": 0.0, "y": 0.0},
                                       MATH_FUNCTIONS)  # fmt: skip
                except ExpressionError as exc:
                    raise doc.error(
                        (*where, "terrain"),
                        f"{_where((*where, 'terrain'))}: {exc}",
                        "write powers of x and y with constant exponents (x**2, not 2**x)",
                    ) from exc
            if _eval_or_fail(arm.rolling.resistance, env, doc, (*where, "resistance")) < 0:
                raise doc.error(
                    (*where, "resistance"),
                    "a rolling-resistance coefficient must be >= 0",
                    "give resistance >= 0",
                )
            speed = _eval_or_fail(
                arm.rolling.resistance_speed, env, doc, (*where, "resistance_speed")
            )
            if speed <= 0:
                raise doc.error(
                    (*where, "resistance_speed"),
                    "the rolling-resistance smoothing speed must be positive",
                    "give resistance_speed > 0 (rad/s)",
                )
        for key, place in (("base", arm.base), ("tip", arm.tip)):
            for part, vec in (("position", place.position), ("rpy", place.rpy)):
                for i, v in enumerate(vec):
                    _eval_or_fail(v, env, doc, ("arms", a, key, part, i))
    for i, g in enumerate(topology.gravity):
        _eval_or_fail(g, env, doc, ("gravity", i))
    if not any(m > 0 for arm_masses in masses for m in arm_masses):
        raise doc.error(("arms",), "every link is massless", "give the links their masses")
    carried = _carried_mass(topology, masses)
    for a, arm in enumerate(topology.arms):
        for k, link in enumerate(arm.links):
            if link.joint.nv and carried[a][k] <= 0:
                raise doc.error(
                    ("arms", a, "links", k, "joint"),
                    f"joint {link.joint.name!r} moves only massless links "
                    "(its row of the mass matrix would be zero)",
                    f"give link {link.name!r} or a link after it a mass, or make the joint fixed",
                )


def _check_grasps(topology: Topology, doc: _Located) -> None:
    """Loads: masses and inertias valid; every grasp names an arm; one load per arm tip."""
    env = topology.parameter_defaults
    arms = {arm.name for arm in topology.arms}
    holder: dict[str, str] = {}
    seen: set[str] = set()
    for i, load in enumerate(topology.loads):
        path = ("loads", i)
        if load.name in seen:
            raise TopologyError(
                doc.file,
                load.line,
                f"duplicate load name {load.name!r}",
                "give every load its own name",
            )
        seen.add(load.name)
        mass = _eval_or_fail(load.mass, env, doc, (*path, "mass"))
        if mass < 0:
            raise doc.error((*path, "mass"), f"negative mass {mass:g} kg", "use a mass >= 0")
        _check_inertia(f"load {load.name!r}", load.inertia, mass, env, doc, path)
        for j, grasp in enumerate(load.grasps):
            where = (*path, "grasps", j, "arm")
            if grasp.arm not in arms:
                close = difflib.get_close_matches(grasp.arm, sorted(arms), n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                raise doc.error(
                    where,
                    f"grasp names unknown arm {grasp.arm!r}",
                    f"{hint}arms are: {', '.join(sorted(arms))}",
                )
            if grasp.arm in holder:
                raise doc.error(
                    where,
                    f"the tip of arm {grasp.arm!r} already holds {holder[grasp.arm]!r}",
                    "an arm tip can hold one load once",
                )
            holder[grasp.arm] = load.name
            if j == 0 and grasp.kind != "rigid":
                raise doc.error(
                    (*path, "grasps", j, "type"),
                    f"the first grasp of {load.name!r} is {grasp.kind}; it carries the load",
                    "make the first grasp rigid, or list a rigid grasp first",
                )
            for key, vec in (("position", grasp.position), ("rpy", grasp.rpy)):
                for k, v in enumerate(vec):
                    _eval_or_fail(v, env, doc, (*path, "grasps", j, key, k))
            if grasp.share < 0 or (grasp.share > 0 and grasp.kind != "rigid"):
                raise doc.error(
                    (*path, "grasps", j, "share"),
                    f"share {grasp.share:g} on a {grasp.kind} grasp",
                    "shares are fractions >= 0, and only rigid grasps carry inertia",
                )
        total = sum(g.share for g in load.grasps)
        if abs(total - 1.0) > 1e-12:
            raise doc.error(
                (*path, "grasps"),
                f"the shares of {load.name!r} add up to {total:g}",
                "make the grasps' shares add up to 1 (a missing share is 0)",
            )


def _check_supports(topology: Topology, doc: _Located) -> None:
    """An arm's base body must be a link of an earlier arm (so the tree is built in order)."""
    earlier: set[str] = set()
    for a, arm in enumerate(topology.arms):
        if arm.base_body and arm.base_body not in earlier:
            later = {lk.name for other in topology.arms[a:] for lk in other.links}
            fix = (
                f"list arm {arm.name!r} after the arm of link {arm.base_body!r}"
                if arm.base_body in later
                else "name a link of an earlier arm"
            )
            raise doc.error(
                ("arms", a, "base", "body"),
                f"base body {arm.base_body!r} is not a link of an earlier arm",
                fix,
            )
        earlier |= {link.name for link in arm.links}


def _check_independent(topology: Topology, doc: _Located) -> None:
    """Requested independent coordinates must be real joint coordinates, each once."""
    names = topology.state_names
    for i, name in enumerate(topology.independent):
        if name not in names:
            close = difflib.get_close_matches(name, names, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise doc.error(
                ("independent", i),
                f"{name!r} is not a joint coordinate",
                f"{hint}coordinates are: {', '.join(names)}",
            )
        if name in topology.independent[:i]:
            raise doc.error(("independent", i), f"{name!r} is listed twice", "list it once")
    if topology.independent and not topology.loads:
        raise doc.error(
            ("independent",),
            "independent coordinates without loads",
            "a tree's coordinates are all independent; remove the key",
        )


def _check_forces(topology: Topology, doc: _Located) -> None:
    """Force elements: unique names, known bodies, physical rates, nonzero directions."""
    env = topology.parameter_defaults
    bodies = {link.name for arm in topology.arms for link in arm.links}
    bodies |= {load.name for load in topology.loads}
    seen: set[str] = set()
    for i, element in enumerate(topology.forces):
        path = ("forces", i)
        if element.name in seen:
            raise doc.error(
                (*path, "name"),
                f"duplicate force element name {element.name!r}",
                "give every force element its own name",
            )
        seen.add(element.name)
        for end, key in zip(
            element.ends, ("at",) if element.kind == "force" else ("from", "to"), strict=True
        ):
            if end.body and end.body not in bodies:
                close = difflib.get_close_matches(end.body, sorted(bodies), n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                raise doc.error(
                    (*path, key, "body"),
                    f"unknown body {end.body!r}",
                    f"{hint}use a link or load name, or omit body for the world",
                )
            for k, v in enumerate(end.point):
                _eval_or_fail(v, env, doc, (*path, key, "point", k))
        for key in ("stiffness", "cubic_stiffness", "damping", "free_length"):
            if _eval_or_fail(getattr(element, key), env, doc, (*path, key)) < 0:
                raise doc.error(
                    (*path, key), f"{element.name!r} has a negative {key}", "use a value >= 0"
                )
        if element.kind == "force":
            d = [
                _eval_or_fail(v, env, doc, (*path, "direction", k))
                for k, v in enumerate(element.direction)
            ]
            if math.hypot(*d) < 1e-12:
                raise doc.error(
                    (*path, "direction"), "the force direction is zero", "give a nonzero direction"
                )
            _eval_or_fail(element.magnitude, env, doc, (*path, "magnitude"))
        elif all(not end.body for end in element.ends):
            raise doc.error(
                path,
                f"{element.name!r} joins the world to itself",
                "attach at least one end to a body",
            )


def parse_topology(text: str, file: str = "<string>") -> Topology:
    """Parse and validate topology YAML ``text``; ``file`` names it in error messages.

    Raises :class:`TopologyError` for every problem, never another exception.
    """
    data, doc = load_yaml(text, file)
    from soagen.model.urdf import expand_urdf_arms  # imports TopologyError from here

    data = expand_urdf_arms(data, doc)  # URDF arm entries -> the YAML arm form (docs)
    _check_structure(data, doc)
    _check_names(data, doc)
    parameters = _parameters(data, doc)
    builder = _Builder(doc, {p.name for p in parameters})
    topology = Topology(
        name=data["name"],
        description=data.get("description", ""),
        source=file,
        sha256=hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest(),
        gravity=builder.vec3(data.get("gravity"), ("gravity",), DEFAULT_GRAVITY),
        parameters=parameters,
        arms=tuple(builder.arm(s, ("arms", i)) for i, s in enumerate(data["arms"])),
        loads=tuple(builder.load(s, ("loads", i)) for i, s in enumerate(data.get("loads", []))),
        independent=tuple(data.get("independent", [])),
        forces=tuple(builder.force(s, ("forces", i)) for i, s in enumerate(data.get("forces", []))),
    )
    _check_unique_names(topology, doc)
    _check_grasps(topology, doc)
    _check_mass_properties(topology, doc)
    _check_supports(topology, doc)
    _check_independent(topology, doc)
    _check_forces(topology, doc)
    variables = frozenset(topology.output_variables)
    outputs = data.get("outputs") or {}
    return replace(
        topology,
        outputs=tuple(
            (name, builder.scalar(value, ("outputs", name), variables, OUTPUT_NAMES_HELP))
            for name, value in outputs.items()
        ),
    )


def check_parameter_values(topology: Topology, values: Mapping[str, float]) -> str | None:
    """Recheck ``topology`` with some parameters set to ``values``: None, or the problem.

    The same rules as at loading (masses >= 0, inertias positive semidefinite and obeying
    the triangle inequality, rates >= 0, finite values of physical size, every joint moving
    some mass), e.g. for a scenario's parameter overrides. The problem is one line naming
    the topology file's entry that breaks a rule.
    """
    bad = [name for name, v in values.items() if not math.isfinite(v)]
    if bad:
        return f"parameter {bad[0]!r} is not a finite number"
    changed = replace(
        topology,
        parameters=tuple(
            replace(p, default=float(values.get(p.name, p.default))) for p in topology.parameters
        ),
    )
    doc = _Located(topology.source)
    try:
        _check_grasps(changed, doc)
        _check_mass_properties(changed, doc)
        _check_forces(changed, doc)
    except TopologyError as exc:
        return f"{exc.problem} in {exc.file} ({exc.fix})"
    return None


def load_topology(path: str | Path) -> Topology:
    """Read, parse and validate the topology file at ``path``."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise TopologyError(str(path), None, "no such file", "check the path") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise TopologyError(
            str(path), None, f"cannot read: {exc}", "give a UTF-8 YAML file"
        ) from exc
    return parse_topology(text, str(path))


__all__ = [
    "Arm",
    "Attachment",
    "Expr",
    "ForceElement",
    "Grasp",
    "Inertia",
    "Joint",
    "Link",
    "Load",
    "Parameter",
    "Placement",
    "Rolling",
    "Topology",
    "TopologyError",
    "check_parameter_values",
    "load_topology",
    "load_yaml",
    "parse_topology",
]
