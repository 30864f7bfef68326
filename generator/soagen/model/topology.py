"""Stage 1's data: the frozen description of a model, its constants and :class:`TopologyError`.

A :class:`Topology` holds arms of links (each with its joint and mass properties), the
loads their tips hold, force elements, parameters and derived outputs. Values are floats
or expressions over the parameters (:data:`~soagen.model.expressions.Scalar`), in SI units:
lengths m, angles rad, masses kg, inertias kg m^2 (about the centre of mass, link axes).

Frames (README §Notation): each link k has its frame O_k at its joint. ``offset`` is
l_{k-1,k} from O_{k-1} to the joint frame, in O_{k-1} axes, ``rpy`` the fixed rotation of
the joint frame in O_{k-1}; at zero joint position the link frame is the joint frame.

A file is read into these classes by :func:`soagen.model.parse.parse_topology` and
:func:`~soagen.model.parse.load_topology` (the entry points; this module does not
re-export them, so that it imports nothing of the parser). The later stages import the
classes from here.
"""

from __future__ import annotations

import keyword
import re
from dataclasses import dataclass, replace

from soagen.model.expressions import CONSTANTS, FUNCTIONS, Scalar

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
MAX_MAGNITUDE = 1e12
"""Largest magnitude of any length, mass, inertia, rate or angle at the default values."""
NAME_PATTERN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def load_body(j: int) -> str:
    """The name the outputs give load j (CSV pose columns ``load0_x``, ..., the animation)."""
    return f"load{j}"


LOAD_BODY = re.compile(r"load[0-9]+")
"""Body names taken by the loads (:func:`load_body`): no link may use one."""
RESERVED_NAMES: frozenset[str] = frozenset((*FUNCTIONS, *CONSTANTS, *keyword.kwlist))
"""Names a parameter may not have: expression functions, constants and Python keywords."""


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

    def __reduce__(self) -> tuple[type[TopologyError], tuple[str, int | None, str, str]]:
        """Pickle by the constructor's arguments (the error crosses processes: soagen.isolate)."""
        return (type(self), (self.file, self.line, self.problem, self.fix))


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


TIRE_LAWS = ("no_slip", "magic_formula")
"""The force laws of a rolling contact's horizontal tire springs (``rolling.law.type``)."""


@dataclass(frozen=True)
class TireLaw:
    """A slip law for a rolling base's horizontal tire springs (``rolling.law``).

    ``magic_formula``: the two ``springs`` (prismatic joints before the wheel, horizontal,
    orthogonal axes, equal stiffness k and damping c) become the relaxation element of a
    single-contact-point transient tire (Pacejka, Tire and Vehicle Dynamics, ch. 7): in the
    wheel's heading frame (longitudinal, lateral) the force is the simplified Magic Formula
    F = D sin(C atan(B s)), D = mu N, B = K / (C D), of the transient slip s = d / sigma
    (d the deflection, sigma = K / k the relaxation length, K = K_x N or K_y N the slip
    stiffness), combined slip through one normalised slip magnitude, |F| <= mu N; the
    contact patch slides on the ground at |V_x| d / sigma. ``mu`` the peak friction
    coefficient, ``C_x``, ``C_y`` the shape factors, ``K_x`` (per unit slip ratio) and
    ``K_y`` (per rad) the slip stiffnesses per unit normal load (1), ``load_floor`` N_0 (N)
    the normal load below which sigma is held at its value near N_0 / 2 (no infinitely
    fast relaxation as the wheel lifts off), ``speed_floor`` v_0 (m/s) smoothing |V_x| to
    sqrt(V_x^2 + v_0^2). See docs/topology.md, "Tire laws".
    """

    type: str
    springs: tuple[str, str]
    mu: Scalar
    C_x: Scalar
    C_y: Scalar
    K_x: Scalar
    K_y: Scalar
    load_floor: Scalar
    speed_floor: Scalar
    line: int | None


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
    law: TireLaw | None = None
    """The horizontal tire springs' slip law; None is ``no_slip`` (the patch never slides)."""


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

    @property
    def slip_arms(self) -> tuple[Arm, ...]:
        """The rolling arms whose tire has a slip law (``rolling.law`` set; no_slip is None)."""
        return tuple(arm for arm in self.arms if arm.rolling is not None and arm.rolling.law)

    @property
    def slip_springs(self) -> frozenset[str]:
        """Joints whose spring and damper a slip law replaces (its horizontal springs)."""
        return frozenset(
            name for arm in self.slip_arms if arm.rolling and arm.rolling.law
            for name in arm.rolling.law.springs
        )  # fmt: skip


__all__ = [
    "DEFAULT_GRAVITY",
    "JOINT_DOF",
    "MAX_MAGNITUDE",
    "NAME_PATTERN",
    "RESERVED_NAMES",
    "TIRE_LAWS",
    "ZERO3",
    "Arm",
    "Attachment",
    "ForceElement",
    "Grasp",
    "Inertia",
    "Joint",
    "Link",
    "Load",
    "Parameter",
    "Placement",
    "Rolling",
    "TireLaw",
    "Topology",
    "TopologyError",
    "Vec3",
]
