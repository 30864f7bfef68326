"""The tree reference's model data: the topology's links as bodies, all values evaluated.

Job: turn a parsed :class:`~soagen.model.topology.Topology` (at fixed parameter values)
into the float data the numpy reference computes with: one :class:`Body` per link (joint,
tree placement, inertia, joint spring and damper), one :class:`Tip` per arm, the force
elements (:class:`Element`, their ends :class:`Anchor`) and the rolling contacts
(:class:`RollingArm`, with the terrain compiled once by SymPy). :class:`TreeBodies` holds
them and checks the argument vectors; the layers above (:mod:`.tree_kinematics`,
:mod:`.tree_forces`, :mod:`.numeric`) add kinematics, forces and dynamics.

Units SI (m, kg, kg m^2, rad, N/m, N s/m). Frames: a body's ``x_tree`` / ``r_tree`` /
``p_tree`` place its joint frame in its parent's link frame (the world for an arm's first
link, with the arm's base placement folded in); inertias are about the link origin in link
axes; a force element's end sits in its carrier body's link frame (or the world). A load
is not a body: a point on it is carried by the tip frame of its first grasp's arm. The
conventions and the rolling-base derivation are in :mod:`soagen.reference.numeric`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from soagen.model.expressions import Expr, Scalar, evaluate_float
from soagen.model.topology import Attachment, ForceElement, Link, Placement, Rolling, Topology
from soagen.reference.spatial_np import plucker, rpy_matrix, spatial_inertia
from soagen.reference.tire_law import SlipLaw

__all__ = ["Anchor", "Body", "Element", "RollingArm", "Terrain", "Tip", "TreeBodies"]


@dataclass(frozen=True)
class Body:
    """One link as a body of the tree, all scalars evaluated to floats."""

    parent: int  # index of the parent body, -1 for the world
    arm: int
    kind: str
    axis: np.ndarray  # joint axis in the joint frame (revolute / prismatic)
    sequence: str  # spherical rotation axes
    dofs: slice  # its entries of q
    x_tree: np.ndarray  # motion transform parent frame -> joint frame
    r_tree: np.ndarray  # rotation of the joint frame in the parent frame
    p_tree: np.ndarray  # joint-frame origin in the parent frame (m)
    mass: float
    com: np.ndarray
    inertia: np.ndarray  # spatial inertia about the link origin, link axes
    stiffness: np.ndarray
    rest: np.ndarray
    damping: np.ndarray
    radius: float = 0.0  # rolling contacts: wheel radius (m)
    ground: float = 0.0  # rolling arms: height of the ground plane (m, world z)
    contact: slice = field(default_factory=lambda: slice(0, 0))  # rolling arms: (x, y) in q
    at_contact: bool = False  # a rolling arm's first link: its joint sits at the contact G


@dataclass(frozen=True)
class Tip:
    """An arm's tip frame: its body and its placement in that body's link frame."""

    body: int
    rotation: np.ndarray
    position: np.ndarray


@dataclass(frozen=True)
class Anchor:
    """A force element's end: a point fixed on a body of the tree, or on the world."""

    body: int  # index of the carrying body, -1 for the world
    rotation: np.ndarray  # the attachment body's axes in the carrier's link axes
    point: np.ndarray  # the point in the carrier's link coordinates (world: world, m)


@dataclass(frozen=True)
class Element:
    """One force element, all scalars evaluated to floats."""

    name: str
    kind: str  # spring, damper, spring_damper or force
    anchors: tuple[Anchor, ...]
    stiffness: float  # N/m
    cubic_stiffness: float  # N/m^3
    free_length: float  # m
    damping: float  # N s/m
    direction: np.ndarray  # unit vector in the anchor body's axes, or world axes
    world_frame: bool
    magnitude: float  # N (constant force)
    input_index: int  # entry of tau for an input force, -1 otherwise


Terrain = Callable[[float, float], tuple[float, float, float]]
"""A terrain ``(x, y) -> (h, dh/dx, dh/dy)`` (m, 1, 1) at fixed parameter values."""


@dataclass(frozen=True)
class RollingArm:
    """One rolling arm's contact data, all scalars evaluated to floats."""

    wheel: int  # body index of the wheel (its rolling joint)
    first: int  # body index of the arm's first link: its joint sits at the contact G
    tire: int  # dof index of the vertical tire joint, -1 for none
    spin: int  # dof index of the wheel's spin
    terrain: Terrain | None  # h(x, y) under the contact, None for flat
    resistance: float  # f_r
    resistance_speed: float  # s_0 (rad/s)
    law: SlipLaw | None = None  # the horizontal springs' slip law, None for no slip


def _terrain_function(terrain: Scalar | None, env: Mapping[str, float]) -> Terrain | None:
    """``(x, y) -> (h, dh/dx, dh/dy)`` of a terrain expression at the parameters ``env``.

    The gradient is exact (SymPy differentiates the expression once; the three results are
    compiled with ``lambdify`` to plain ``math`` calls), not a finite difference.
    """
    if terrain is None:
        return None
    if not isinstance(terrain, Expr):
        height = float(terrain)
        return lambda x, y: (height, 0.0, 0.0)
    import sympy as sp  # only models with a terrain pay for the import

    x, y = sp.symbols("x y", real=True)
    functions = {
        "sin": sp.sin,
        "cos": sp.cos,
        "tan": sp.tan,
        "sqrt": sp.sqrt,
        "atan2": sp.atan2,
        "if_positive": lambda x, a, b: sp.Piecewise((a, x > 0), (b, True)),
        "pi": lambda: sp.pi,
    }
    values = {k: v for k, v in env.items() if k not in ("x", "y")}
    h = sp.sympify(terrain.evaluate({**values, "x": x, "y": y}, functions))
    compiled = sp.lambdify((x, y), [h, sp.diff(h, x), sp.diff(h, y)], modules="math")

    def evaluate(px: float, py: float) -> tuple[float, float, float]:
        h0, hx, hy = compiled(float(px), float(py))
        return float(h0), float(hx), float(hy)

    return evaluate


def _floats(values: Sequence[object], env: Mapping[str, float]) -> np.ndarray:
    return np.array([evaluate_float(v, env) for v in values], dtype=float)  # type: ignore[arg-type]


def _placement(place: Placement, env: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
    return rpy_matrix(*_floats(place.rpy, env)), _floats(place.position, env)


# --------------------------------------------------------------------------- the bodies


class TreeBodies:
    """The bodies, tips, force elements and rolling contacts of a :class:`Topology`.

    The base of :class:`~soagen.reference.numeric.NumericModel` (see there for the
    arguments, units and the coordinates ``q`` (``nq``) and ``qd`` (``nv``)): built once
    at fixed parameter values, every attribute is float data; the methods only check the
    shapes of argument vectors.
    """

    def __init__(self, topology: Topology, params: Mapping[str, float] | None = None) -> None:
        topology = topology.pseudo_joints_welded()  # pseudo joints are held at zero
        env = dict(topology.parameter_defaults)
        unknown = sorted(set(params or {}) - set(env))
        if unknown:
            raise KeyError(f"unknown parameter(s) {unknown}; the topology defines {sorted(env)}")
        env.update({k: float(v) for k, v in (params or {}).items()})
        self.topology = topology
        self.params: dict[str, float] = env
        self.gravity: np.ndarray = _floats(topology.gravity, env)
        self.bodies: list[Body] = []
        self.tips: list[Tip] = []
        self.nv: int = 0
        body_of: dict[str, int] = {}
        first_body: dict[int, int] = {}  # arm -> its first body
        for a, arm in enumerate(topology.arms):
            base_r, base_p = _placement(arm.base, env)
            first_body[a] = len(self.bodies)
            for k, link in enumerate(arm.links):
                if k == 0:  # the base sits in the world or on a link of an earlier arm
                    parent = body_of[arm.base_body] if arm.base_body else -1
                else:
                    parent = len(self.bodies) - 1
                body_of[link.name] = len(self.bodies)
                self.bodies.append(self._make_body(link, parent, a, base_r, base_p, env, k))
            tip_r, tip_p = _placement(arm.tip, env)
            self.tips.append(Tip(len(self.bodies) - 1, tip_r, tip_p))
        self.first_bodies: tuple[int, ...] = tuple(first_body[a] for a in range(len(topology.arms)))
        """Per arm: the index of its first body (the link its base joint moves)."""
        self.wheels: tuple[int, ...] = tuple(
            i for i, b in enumerate(self.bodies) if b.kind == "rolling"
        )
        """Body indices of the rolling contacts (wheels), arm order."""
        self.n_wheels: int = len(self.wheels)
        self.nq: int = self.nv + 2 * self.n_wheels
        self.rolling: list[RollingArm] = self._make_rolling(body_of, first_body, env)
        """Per wheel (arm order): its arm's first body, tire joint, terrain, resistance."""
        self.actuated: tuple[int, ...] = topology.actuated_dofs
        self.input_names: tuple[str, ...] = topology.input_names
        self.stiffness: np.ndarray = np.concatenate([b.stiffness for b in self.bodies])
        self.rest: np.ndarray = np.concatenate([b.rest for b in self.bodies])
        self.damping: np.ndarray = np.concatenate([b.damping for b in self.bodies])
        self.constant_torque: np.ndarray = np.array(
            [evaluate_float(v, env) for j in topology.joints for v in j.torque], dtype=float
        )
        for contact in self.rolling:  # a slip law's springs act through the law only
            if contact.law is not None:
                self.stiffness[list(contact.law.springs)] = 0.0
                self.damping[list(contact.law.springs)] = 0.0
        self.unilateral: np.ndarray = np.array(
            [j.unilateral for j in topology.joints for _ in range(j.nv)], dtype=bool
        )  # contact springs: push only, only while q < rest
        self._link_index: dict[str, int] = {
            link.name: i
            for i, link in enumerate(link for arm in topology.arms for link in arm.links)
        }
        self.elements: list[Element] = []
        n_inputs = len(self.actuated)
        for element in topology.forces:
            index = -1
            if element.kind == "force" and element.is_input:
                index, n_inputs = n_inputs, n_inputs + 1
            self.elements.append(self._make_element(element, index, env))

    def _make_rolling(
        self, body_of: Mapping[str, int], first_body: Mapping[int, int], env: Mapping[str, float]
    ) -> list[RollingArm]:
        """Per wheel (arm order): its :class:`RollingArm`, tire joint checked.

        Gives the wheel and its arm's first body their ``contact`` slice of q (the
        contacts' (x, y) follow the joints).
        """
        rolling: list[RollingArm] = []
        for k, i in enumerate(self.wheels):  # contacts follow the joints in q
            contact = slice(self.nv + 2 * k, self.nv + 2 * k + 2)
            a = self.bodies[i].arm
            spec = self.topology.arms[a].rolling
            assert spec is not None
            first = first_body[a]
            for j in {i, first}:
                self.bodies[j] = replace(self.bodies[j], contact=contact)
            tire = -1
            if spec.tire:
                t = body_of[spec.tire]
                if not (self.bodies[t].arm == a and first <= t < i):
                    raise ValueError(f"tire joint {spec.tire!r} is not a tire link of arm {a}")
                if self.bodies[t].kind != "prismatic" or not np.array_equal(
                    self.bodies[t].axis, [0.0, 0.0, 1.0]
                ):
                    raise ValueError(f"tire joint {spec.tire!r}: prismatic along [0, 0, 1]")
                tire = self.bodies[t].dofs.start
            resistance = evaluate_float(spec.resistance, env)
            if resistance and tire < 0:
                raise ValueError(f"arm {a}: rolling resistance needs a tire joint")
            rolling.append(
                RollingArm(
                    wheel=i,
                    first=first,
                    tire=tire,
                    spin=self.bodies[i].dofs.start + 2,
                    terrain=_terrain_function(spec.terrain, env),
                    resistance=resistance,
                    resistance_speed=evaluate_float(spec.resistance_speed, env),
                    law=self._slip_law(spec, body_of, a, tire, env),
                )
            )
        return rolling

    def _slip_law(
        self,
        spec: Rolling,
        body_of: Mapping[str, int],
        a: int,
        tire: int,
        env: Mapping[str, float],
    ) -> SlipLaw | None:
        """A rolling arm's :class:`SlipLaw` (None for no slip), its springs checked."""
        law = spec.law
        if law is None:
            return None
        if tire < 0:
            raise ValueError(f"arm {a}: a slip law needs the vertical tire joint")
        springs = [self.bodies[body_of[name]] for name in law.springs]
        for name, body in zip(law.springs, springs, strict=True):
            if body.arm != a or body.kind != "prismatic" or body.axis[2] != 0.0:
                raise ValueError(f"slip-law spring {name!r}: a horizontal tire joint of arm {a}")
        axes = np.array([body.axis[:2] for body in springs]).T
        if not np.allclose(axes.T @ axes, np.eye(2), atol=1e-9):
            raise ValueError(f"arm {a}: the slip-law springs' axes must be orthonormal")
        value = {k: evaluate_float(getattr(law, k), env) for k in
                 ("mu", "C_x", "C_y", "K_x", "K_y", "load_floor", "speed_floor")}  # fmt: skip
        return SlipLaw(
            springs=(springs[0].dofs.start, springs[1].dofs.start),
            axes=axes,
            k=float(springs[0].stiffness[0]),
            c=float(springs[0].damping[0]),
            mu=value["mu"],
            C=np.array([value["C_x"], value["C_y"]]),
            K=np.array([value["K_x"], value["K_y"]]),
            load_floor=value["load_floor"],
            speed_floor=value["speed_floor"],
        )

    def _make_body(
        self,
        link: Link,
        parent: int,
        arm: int,
        base_r: np.ndarray,
        base_p: np.ndarray,
        env: Mapping[str, float],
        index: int,
    ) -> Body:
        """Body of ``link``, the ``index``-th link of arm ``arm``."""
        joint = link.joint
        r_tree = rpy_matrix(*_floats(link.rpy, env))
        p_tree = _floats(link.offset, env)
        rolling = self.topology.arms[arm].rolling
        if index == 0 and rolling is None:  # fold in the base placement (world or a link)
            r_tree, p_tree = base_r @ r_tree, base_p + base_r @ p_tree
        radius = ground = 0.0
        wheel = -1 if rolling is None else rolling.wheel
        if joint.kind == "rolling" and index != wheel:
            raise ValueError(f"rolling contact {joint.name!r} is not a rolling arm's wheel")
        if index < wheel and (
            joint.kind != "prismatic" or np.any(r_tree != np.eye(3)) or np.any(p_tree != 0.0)
        ):
            raise ValueError(
                f"tire link {link.name!r}: a prismatic joint at the contact, no offset or rpy"
            )
        if rolling is not None:
            ground = evaluate_float(rolling.ground, env)
        if joint.kind == "rolling":  # placed by the contact point: no tree transform
            if joint.sequence != "zxy":
                raise ValueError(f"rolling contact {joint.name!r}: sequence zxy")
            r_tree, p_tree = np.eye(3), np.zeros(3)
            radius = evaluate_float(joint.radius, env)
        mass = evaluate_float(link.mass, env)
        com = _floats(link.com, env)
        inertia_com = np.array([_floats(row, env) for row in link.inertia.rows()])
        dofs = slice(self.nv, self.nv + joint.nv)
        self.nv += joint.nv
        return Body(
            parent=parent,
            arm=arm,
            kind=joint.kind,
            axis=np.array(joint.axis, dtype=float),
            sequence=joint.sequence,
            dofs=dofs,
            x_tree=plucker(r_tree.T, p_tree),
            r_tree=r_tree,
            p_tree=p_tree,
            mass=mass,
            com=com,
            inertia=spatial_inertia(mass, com, inertia_com),
            stiffness=_floats(joint.stiffness, env),
            rest=_floats(joint.rest, env),
            damping=_floats(joint.damping, env),
            radius=radius,
            ground=ground,
            at_contact=rolling is not None and index == 0,
        )

    def _make_anchor(self, end: Attachment, env: Mapping[str, float]) -> Anchor:
        point = _floats(end.point, env)
        if not end.body:
            return Anchor(-1, np.eye(3), point)
        if end.body in self._link_index:
            return Anchor(self._link_index[end.body], np.eye(3), point)
        load = next((ld for ld in self.topology.loads if ld.name == end.body), None)
        if load is None:
            raise KeyError(f"force element attached to unknown body {end.body!r}")
        grasp = load.grasps[0]  # the load rides on the tip of its first grasp's arm
        arm = next(a for a, arm in enumerate(self.topology.arms) if arm.name == grasp.arm)
        tip = self.tips[arm]
        r_lt, p_lt = rpy_matrix(*_floats(grasp.rpy, env)), _floats(grasp.position, env)
        r_nl = tip.rotation @ r_lt.T  # load frame in the carrier's link frame
        p_nl = tip.position - r_nl @ p_lt
        return Anchor(tip.body, r_nl, p_nl + r_nl @ point)

    def _make_element(
        self, element: ForceElement, input_index: int, env: Mapping[str, float]
    ) -> Element:
        direction = _floats(element.direction, env)
        norm = float(np.linalg.norm(direction))
        return Element(
            name=element.name,
            kind=element.kind,
            anchors=tuple(self._make_anchor(end, env) for end in element.ends),
            stiffness=evaluate_float(element.stiffness, env),
            cubic_stiffness=evaluate_float(element.cubic_stiffness, env),
            free_length=evaluate_float(element.free_length, env),
            damping=evaluate_float(element.damping, env),
            direction=direction / norm if norm > 0.0 else direction,
            world_frame=element.frame == "world",
            magnitude=evaluate_float(element.magnitude, env),
            input_index=input_index,
        )

    # ------------------------------------------------------------------ argument checks

    def _vector(self, x: object, name: str) -> np.ndarray:
        arr = np.asarray(x, dtype=float).reshape(-1)
        if arr.shape != (self.nv,):
            raise ValueError(f"{name} has {arr.size} entries, expected nv = {self.nv}")
        return arr

    def _positions(self, q: object, name: str = "q") -> np.ndarray:
        """The full configuration: ``nq`` entries (joints, then the contacts' (x, y))."""
        arr = np.asarray(q, dtype=float).reshape(-1)
        if arr.shape != (self.nq,):
            extra = f" ({self.nv} joints + 2 x {self.n_wheels} contacts)" if self.n_wheels else ""
            raise ValueError(f"{name} has {arr.size} entries, expected nq = {self.nq}{extra}")
        return arr
