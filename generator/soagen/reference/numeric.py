"""Plain-numpy numerical solution of a topology's tree dynamics (the reference model).

This module is an independent check on the symbolic pipeline: it shares only the parsed
:class:`~soagen.model.topology.Topology` with it and follows Featherstone, *Rigid Body Dynamics
Algorithms* (2008) in body coordinates — 6D Plücker transforms, the recursive
Newton-Euler algorithm (RNEA) for inverse dynamics and the composite-rigid-body algorithm
(CRBA) for the mass matrix.

Conventions
-----------
* Spatial motion vectors are ``[omega; v]`` (rad/s; m/s of the point at the frame origin),
  spatial force vectors ``[n; f]`` (N m about the frame origin; N), both in the axes of
  the frame they are expressed in. ``X = plucker(E, r)`` maps motion vectors from frame A
  to frame B, where ``E`` rotates A coordinates into B coordinates and ``r`` is B's origin
  relative to A's origin in A coordinates; ``X.T`` maps force vectors from B to A.
* Every link has its own frame (its joint frame after the joint's motion). A joint maps
  the fixed joint frame J to the link frame: revolute ``R = Rot(axis, q)``, prismatic
  ``p = axis q``, spherical ``R = R_a(q1) R_b(q2) R_c(q3)`` for ``sequence`` "abc", fixed
  none. The parent of an arm's first link is the world, or the link its base sits on
  (``arm.base_body``); its tree transform contains the arm's base placement. rpy means
  ``Rz(yaw) Ry(pitch) Rx(roll)``.
* Gravity enters as a fictitious upward acceleration of the world (Featherstone §5.3).
* Generalized coordinates ``q`` are ordered arm by arm, base to tip (``topology.dof_names``);
  ``qd`` is their time derivative (for spherical joints the Euler-angle rates).
* Force elements (``topology.forces``) act at points fixed on links, loads or the world.
  A load is not a body of this tree: its points are carried by the tip frame T of its
  first grasp's arm, with the load frame ``R_WL = R_WT R_LT^T``, ``p_WL = p_T - R_WL p_LT``.
  Each point force ``f`` (world axes) adds ``J_point^T f`` to the joint forces, with the
  point Jacobian from this module's own kinematics.

Rolling bases
-------------
An arm with ``arm.rolling`` has a wheel, link ``arm.rolling.wheel`` of the arm, joined to
its parent by a *rolling contact* (joint kind ``rolling``; ``sequence`` "zxy", radius
``r``) with the three angles heading ``q1`` (about world z), camber ``q2`` and spin ``q3``
(about the 2nd and 3rd axes ``b`` = x, ``c`` = y of the sequence). The arm's base is the
ground contact ``G = (x, y, Z)`` on the plane z = Z, whose material point has zero
velocity; ``(x, y)`` are part of the configuration: ``q`` is the joint coordinates (``nv``
of them) followed by ``(x, y)`` of every rolling contact in arm order
(``nq = nv + 2 n_wheels``, the topology's ``position_names``); ``qd`` and ``qdd`` are joint
rates only. The links before the wheel (none, or a few) are *tire links*: prismatic
joints with frames at the contact, parallel to the world (no offset, no rpy); the first
sits at ``G`` (its tree placement is ``(1, G)``), and they translate the wheel's contact
point to ``P' = G + sum_i a_i q_i``. Without tire links ``P' = G`` and the wheel's parent
is the world. Derived here (not taken from elsewhere):

* the link frame is the wheel centre ``C = P' + rho``, ``rho = R_z(q1) R_b(q2) [0, 0, r]``,
  its axes ``R = R_z(q1) R_b(q2) R_c(q3)`` (the parent has world axes); in link axes
  ``rho_L = R^T rho = R_c(q3)^T [0, 0, r]`` depends on the spin only;
* no slip relative to the parent: the wheel's material point at ``P'`` (``-rho_L`` from
  the link origin) moves with the parent (at rest for the world, the tire links'
  velocity ``sum a_i qd_i`` otherwise), so the joint's relative twist in link coordinates
  is ``[w; w x rho_L]``, ``w = A(q) qd`` (``A``: the spherical joint's angular subspace),
  i.e. ``S = [A; -skew(rho_L) A]``, and the joint transform is ``X_up = plucker(R^T, rho)``
  (``plucker(R^T, G + rho)`` from the world);
* the link frame is body fixed, so its spatial acceleration in link coordinates is
  ``X_up a_parent + S qdd + c_J + v x (S qd)`` (Featherstone's recursion) with
  ``c_J = dS/dt qd = [Adot qd; Adot qd x rho_L + w x rho_L_dot]``,
  ``rho_L_dot = -(e_c x rho_L) q3d``: for the world as parent (``v = S qd``) this is
  ``d/dt (S qd)``; for a translating tire parent ``[0; u]`` (parent axes) the derivative
  of ``v = [0; R^T u] + S qd`` adds exactly ``[0; R^T u_dot] - [0; w x R^T u] =
  X_up a_parent + v x (S qd)``. (A tire link's frame slides with ``G``, but a translating
  body's spatial velocity and acceleration are the same at every point.) Its classical
  form gives the material contact point the acceleration ``-w x ((e_c q3d) x rho_L)``
  relative to the parent (``r s^2`` towards the centre when rolling straight at spin rate
  ``s``), not zero;
* the contact point moves on the ground with ``G_dot = R (e_c x rho_L) q3d = (h x rho)
  q3d`` (``h = R e_c`` the axle; :meth:`NumericModel.contact_rates`); ``q_dot = N(q) qd``
  (:meth:`NumericModel.position_rate_map`);
* a pose change at fixed contact: ``dC/dq_i = (A_i x rho_L)`` (link axes) for heading and
  camber, 0 for the spin, a tire coordinate translates by its axis, and ``dG/d(x, y) =
  e_x, e_y`` translates the whole arm: the configuration Jacobian
  :meth:`NumericModel.tip_pose_jacobian` (``tip_jacobian = tip_pose_jacobian N``).

Tire, terrain and rolling resistance. ``arm.rolling.tire`` names a tire joint (axis
``[0, 0, 1]``; coordinate ``z``, stiffness ``k``, rest ``z0``, damping ``c``); the terrain
``h(x, y)`` (an expression over the parameters and the contact's ``x, y``) lifts the
ground end of its spring and damper: ``T_tire = -k (z - z0 - h) - c (zd - h_dot)``,
``h_dot = h_x x_dot + h_y y_dot`` with ``(x_dot, y_dot) = G_dot`` (a unilateral tire:
``max(0, T_tire)`` while ``z - h < z0``, else 0; potential ``k (z - z0 - h)^2 / 2``,
unilateral: only while ``z - h < z0``). The gradient is exact: SymPy differentiates the
terrain once per model (:func:`_terrain_function`). Without damping the terrain does the
power ``dE/dt = T_tire h_dot`` on the system. The rolling resistance adds
``-f_r N r s / sqrt(s^2 + s_0^2)`` to the spin's generalized force (``s = q3d``,
``N = T_tire``), a torque between the wheel and its parent (:meth:`NumericModel.tire_forces`
gives ``T_tire``, ``h``, ``h_dot``).

The ground's contact force on a wheel arm (:meth:`NumericModel.contact_forces`) is the
force part of the spatial force the RNEA transmits from the world to the arm's first link
(the first tire link at ``G``, or the wheel), ``R_first f[3:]``, in the wheel's heading
frame: rows ``[R_z(q1) x; R_z(q1) y; world z]`` components, ``q1`` the wheel's heading.
With massless tire links it is the tire joints' spring-damper forces.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from soagen.model.expressions import Expr, Scalar, evaluate_float
from soagen.model.topology import Attachment, ForceElement, Link, Placement, Topology

__all__ = ["NumericModel", "plucker", "rot_axis", "rpy_matrix"]

_UNIT: dict[str, np.ndarray] = {c: np.eye(3)[i] for i, c in enumerate("xyz")}


# --------------------------------------------------------------------------- 3D / 6D helpers


def skew(w: np.ndarray) -> np.ndarray:
    """Cross-product matrix: ``skew(w) @ u == np.cross(w, u)``."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rot_axis(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` (rad) about the unit vector ``axis`` (Rodrigues)."""
    k = skew(np.asarray(axis, dtype=float))
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    return rot_axis(_UNIT["z"], yaw) @ rot_axis(_UNIT["y"], pitch) @ rot_axis(_UNIT["x"], roll)


def plucker(e: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Motion transform from frame A to B: ``[[E, 0], [-E skew(r), E]]`` (see module doc)."""
    x = np.zeros((6, 6))
    x[:3, :3] = e
    x[3:, 3:] = e
    x[3:, :3] = -e @ skew(r)
    return x


def crm(v: np.ndarray) -> np.ndarray:
    """Spatial cross product for motion vectors: ``crm(v) @ m == v x m``."""
    out = np.zeros((6, 6))
    out[:3, :3] = skew(v[:3])
    out[3:, 3:] = skew(v[:3])
    out[3:, :3] = skew(v[3:])
    return out


def crf(v: np.ndarray) -> np.ndarray:
    """Spatial cross product for force vectors: ``crf(v) @ f == v x* f``."""
    return -crm(v).T


def spatial_inertia(mass: float, com: np.ndarray, inertia_com: np.ndarray) -> np.ndarray:
    """6x6 inertia about the frame origin from mass (kg), COM (m) and COM inertia (kg m^2)."""
    c = skew(com)
    out = np.zeros((6, 6))
    out[:3, :3] = inertia_com + mass * (c @ c.T)
    out[:3, 3:] = mass * c
    out[3:, :3] = mass * c.T
    out[3:, 3:] = mass * np.eye(3)
    return out


# --------------------------------------------------------------------------- model data


@dataclass(frozen=True)
class _Body:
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
class _Tip:
    """An arm's tip frame: its body and its placement in that body's link frame."""

    body: int
    rotation: np.ndarray
    position: np.ndarray


@dataclass(frozen=True)
class _Anchor:
    """A force element's end: a point fixed on a body of the tree, or on the world."""

    body: int  # index of the carrying body, -1 for the world
    rotation: np.ndarray  # the attachment body's axes in the carrier's link axes
    point: np.ndarray  # the point in the carrier's link coordinates (world: world, m)


@dataclass(frozen=True)
class _Element:
    """One force element, all scalars evaluated to floats."""

    name: str
    kind: str  # spring, damper, spring_damper or force
    anchors: tuple[_Anchor, ...]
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
class _RollingArm:
    """One rolling arm's contact data, all scalars evaluated to floats."""

    wheel: int  # body index of the wheel (its rolling joint)
    first: int  # body index of the arm's first link: its joint sits at the contact G
    tire: int  # dof index of the vertical tire joint, -1 for none
    spin: int  # dof index of the wheel's spin
    terrain: Terrain | None  # h(x, y) under the contact, None for flat
    resistance: float  # f_r
    resistance_speed: float  # s_0 (rad/s)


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


@dataclass
class _Kinematics:
    """Per-body transforms of one configuration (and, optionally, velocities)."""

    x_up: list[np.ndarray]  # motion transform parent frame -> link frame
    s: list[np.ndarray]  # motion subspace (6 x n_i) in link coordinates
    c_j: list[np.ndarray]  # velocity-product acceleration of the joint
    v: list[np.ndarray]  # spatial velocity of the link, link coordinates
    rho: list[np.ndarray]  # rolling contacts: centre minus contact point, link axes


def _floats(values: Sequence[object], env: Mapping[str, float]) -> np.ndarray:
    return np.array([evaluate_float(v, env) for v in values], dtype=float)  # type: ignore[arg-type]


def _placement(place: Placement, env: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
    return rpy_matrix(*_floats(place.rpy, env)), _floats(place.position, env)


# --------------------------------------------------------------------------- joints


def _spherical_motion(
    sequence: str, q: np.ndarray, qd: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rotation, angular subspace (3x3) and its time derivative times qd, link axes.

    With ``R = R_a(q1) R_b(q2) R_c(q3)`` the link angular velocity in link axes is
    ``R_c^T R_b^T e_a q1d + R_c^T e_b q2d + e_c q3d``.
    """
    ea, eb, ec = (_UNIT[c] for c in sequence)
    ra, rb, rc = rot_axis(ea, q[0]), rot_axis(eb, q[1]), rot_axis(ec, q[2])
    col1 = rc.T @ rb.T @ ea
    col2 = rc.T @ eb
    s_ang = np.column_stack([col1, col2, ec])
    d_col1 = -np.cross(ec, col1) * qd[2] - rc.T @ np.cross(eb, rb.T @ ea) * qd[1]
    d_col2 = -np.cross(ec, col2) * qd[2]
    sdot_qd = d_col1 * qd[0] + d_col2 * qd[1]
    return ra @ rb @ rc, s_ang, sdot_qd


def _joint_motion(
    body: _Body, q: np.ndarray, qd: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Featherstone's jcalc: (X_J joint frame -> link frame, S, c_J) in link coordinates."""
    c_j = np.zeros(6)
    if body.kind == "revolute":
        x_j = plucker(rot_axis(body.axis, q[0]).T, np.zeros(3))
        s = np.concatenate([body.axis, np.zeros(3)])[:, None]
    elif body.kind == "prismatic":
        x_j = plucker(np.eye(3), body.axis * q[0])
        s = np.concatenate([np.zeros(3), body.axis])[:, None]
    elif body.kind == "spherical":
        rot, s_ang, sdot_qd = _spherical_motion(body.sequence, q, qd)
        x_j = plucker(rot.T, np.zeros(3))
        s = np.vstack([s_ang, np.zeros((3, 3))])
        c_j[:3] = sdot_qd
    else:  # fixed
        x_j = np.eye(6)
        s = np.zeros((6, 0))
    return x_j, s, c_j


def _joint_pose(body: _Body, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation and origin of the link frame in the joint frame (homogeneous form)."""
    if body.kind == "revolute":
        return rot_axis(body.axis, q[0]), np.zeros(3)
    if body.kind == "prismatic":
        return np.eye(3), body.axis * q[0]
    if body.kind == "spherical":
        rot = np.eye(3)
        for c, angle in zip(body.sequence, q, strict=True):
            rot = rot @ rot_axis(_UNIT[c], angle)
        return rot, np.zeros(3)
    return np.eye(3), np.zeros(3)


def _contact_point(body: _Body, q: np.ndarray) -> np.ndarray:
    """The ground contact ``G = (x, y, ground)`` (m, world) of a rolling arm's body."""
    return np.array([q[body.contact][0], q[body.contact][1], body.ground])


def _rolling_motion(
    body: _Body, q: np.ndarray, qd: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A rolling contact: ``(R, rho, S, c_J, rho_L)`` (see the module doc, "Rolling bases").

    ``q`` is the full configuration, ``qd`` the joint rates. ``R``: world rotation of the
    wheel (its parent, the world or a tire link, has world axes); ``rho``: the centre
    relative to the contact point ``P'`` (the parent's origin, or ``G``), world axes (m);
    ``S`` (6 x 3) and ``c_J`` in link coordinates (the joint's motion relative to the
    parent); ``rho_L`` the same as ``rho`` in link axes (m).
    """
    angles, rates = q[body.dofs], qd[body.dofs]
    rot, s_ang, sdot_qd = _spherical_motion(body.sequence, angles, rates)
    e_c = _UNIT[body.sequence[2]]
    rho_l = rot_axis(e_c, angles[2]).T @ np.array([0.0, 0.0, body.radius])
    s = np.vstack([s_ang, np.cross(s_ang.T, rho_l).T])  # v = w x rho_L
    omega = s_ang @ rates
    rho_dot = -np.cross(e_c, rho_l) * rates[2]
    c_j = np.concatenate([sdot_qd, np.cross(sdot_qd, rho_l) + np.cross(omega, rho_dot)])
    return rot, rot @ rho_l, s, c_j, rho_l


# --------------------------------------------------------------------------- the model


class NumericModel:
    """Numerical tree dynamics of a :class:`Topology` at fixed parameter values.

    ``params`` overrides the topology's parameter defaults (unknown names are an error).
    Units are SI: q in rad (revolute, spherical) or m (prismatic), generalized forces in
    N m or N, wrenches ``[torque; force]`` in N m and N, everything world-frame unless
    stated otherwise.

    With rolling arms (module doc, "Rolling bases") every method taking ``q`` takes the
    full configuration (``nq`` entries: the ``nv`` joint coordinates, then ``(x, y)`` of
    every contact point, ``topology.position_names``); ``qd``, ``qdd`` and generalized
    forces have ``nv`` entries. ``wheels`` are the rolling contacts' bodies in arm order,
    ``n_wheels`` their number. Without rolling arms ``nq == nv``.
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
        self.bodies: list[_Body] = []
        self.tips: list[_Tip] = []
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
            self.tips.append(_Tip(len(self.bodies) - 1, tip_r, tip_p))
        self.first_bodies: tuple[int, ...] = tuple(first_body[a] for a in range(len(topology.arms)))
        """Per arm: the index of its first body (the link its base joint moves)."""
        self.wheels: tuple[int, ...] = tuple(
            i for i, b in enumerate(self.bodies) if b.kind == "rolling"
        )
        """Body indices of the rolling contacts (wheels), arm order."""
        self.n_wheels: int = len(self.wheels)
        self.nq: int = self.nv + 2 * self.n_wheels
        self.rolling: list[_RollingArm] = []
        """Per wheel (arm order): its arm's first body, tire joint, terrain, resistance."""
        for k, i in enumerate(self.wheels):  # contacts follow the joints in q
            contact = slice(self.nv + 2 * k, self.nv + 2 * k + 2)
            a = self.bodies[i].arm
            spec = topology.arms[a].rolling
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
            self.rolling.append(
                _RollingArm(
                    wheel=i,
                    first=first,
                    tire=tire,
                    spin=self.bodies[i].dofs.start + 2,
                    terrain=_terrain_function(spec.terrain, env),
                    resistance=resistance,
                    resistance_speed=evaluate_float(spec.resistance_speed, env),
                )
            )
        self.actuated: tuple[int, ...] = topology.actuated_dofs
        self.input_names: tuple[str, ...] = topology.input_names
        self.stiffness = np.concatenate([b.stiffness for b in self.bodies])
        self.rest = np.concatenate([b.rest for b in self.bodies])
        self.damping = np.concatenate([b.damping for b in self.bodies])
        self.constant_torque = np.array(
            [evaluate_float(v, env) for j in topology.joints for v in j.torque], dtype=float
        )
        self.unilateral = np.array(
            [j.unilateral for j in topology.joints for _ in range(j.nv)], dtype=bool
        )  # contact springs: push only, only while q < rest
        self._link_index = {
            link.name: i
            for i, link in enumerate(link for arm in topology.arms for link in arm.links)
        }
        self.elements: list[_Element] = []
        n_inputs = len(self.actuated)
        for element in topology.forces:
            index = -1
            if element.kind == "force" and element.is_input:
                index, n_inputs = n_inputs, n_inputs + 1
            self.elements.append(self._make_element(element, index, env))

    def _make_body(
        self,
        link: Link,
        parent: int,
        arm: int,
        base_r: np.ndarray,
        base_p: np.ndarray,
        env: Mapping[str, float],
        index: int,
    ) -> _Body:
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
        return _Body(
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

    def _make_anchor(self, end: Attachment, env: Mapping[str, float]) -> _Anchor:
        point = _floats(end.point, env)
        if not end.body:
            return _Anchor(-1, np.eye(3), point)
        if end.body in self._link_index:
            return _Anchor(self._link_index[end.body], np.eye(3), point)
        load = next((ld for ld in self.topology.loads if ld.name == end.body), None)
        if load is None:
            raise KeyError(f"force element attached to unknown body {end.body!r}")
        grasp = load.grasps[0]  # the load rides on the tip of its first grasp's arm
        arm = next(a for a, arm in enumerate(self.topology.arms) if arm.name == grasp.arm)
        tip = self.tips[arm]
        r_lt, p_lt = rpy_matrix(*_floats(grasp.rpy, env)), _floats(grasp.position, env)
        r_nl = tip.rotation @ r_lt.T  # load frame in the carrier's link frame
        p_nl = tip.position - r_nl @ p_lt
        return _Anchor(tip.body, r_nl, p_nl + r_nl @ point)

    def _make_element(
        self, element: ForceElement, input_index: int, env: Mapping[str, float]
    ) -> _Element:
        direction = _floats(element.direction, env)
        norm = float(np.linalg.norm(direction))
        return _Element(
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

    # ------------------------------------------------------------------ kinematics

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

    def _kinematics(self, q: np.ndarray, qd: np.ndarray | None = None) -> _Kinematics:
        """Compute transforms, subspaces and (if ``qd`` is given) velocities of every body."""
        qd_ = np.zeros(self.nv) if qd is None else qd
        kin = _Kinematics([], [], [], [], [])
        for body in self.bodies:
            if body.kind == "rolling":
                rot, rho_w, s, c_j, rho = _rolling_motion(body, q, qd_)
                if body.at_contact:  # parent: the world; else a tire link at P' (world axes)
                    rho_w = rho_w + _contact_point(body, q)
                x_up = plucker(rot.T, rho_w)  # parent -> wheel centre frame
            else:
                x_j, s, c_j = _joint_motion(body, q[body.dofs], qd_[body.dofs])
                x_tree = plucker(np.eye(3), _contact_point(body, q)) if body.at_contact else None
                x_up, rho = x_j @ (body.x_tree if x_tree is None else x_tree), np.zeros(3)
            v_parent = np.zeros(6) if body.parent < 0 else kin.v[body.parent]
            kin.x_up.append(x_up)
            kin.s.append(s)
            kin.c_j.append(c_j)
            kin.v.append(x_up @ v_parent + s @ qd_[body.dofs])
            kin.rho.append(rho)
        return kin

    def body_poses(self, q: object) -> list[tuple[np.ndarray, np.ndarray]]:
        """World pose ``(R_W_link, p_W_link)`` of every link frame, arm by arm (m).

        A wheel's link frame is its centre ``C = P + rho`` (module doc, "Rolling bases").
        """
        q_ = self._positions(q)
        poses: list[tuple[np.ndarray, np.ndarray]] = []
        for body in self.bodies:
            r_p, p_p = (np.eye(3), np.zeros(3)) if body.parent < 0 else poses[body.parent]
            if body.at_contact:  # a rolling arm's first joint sits at G (its parent: world)
                p_p = _contact_point(body, q_)
            if body.kind == "rolling":  # the parent (world or tire link) has world axes
                rot, rho, *_ = _rolling_motion(body, q_, np.zeros(self.nv))
                poses.append((rot, p_p + rho))
                continue
            r_j, p_j = r_p @ body.r_tree, p_p + r_p @ body.p_tree
            r_rel, p_rel = _joint_pose(body, q_[body.dofs])
            poses.append((r_j @ r_rel, p_j + r_j @ p_rel))
        return poses

    def tip_poses(self, q: object) -> list[tuple[np.ndarray, np.ndarray]]:
        """World pose ``(R_W_tip, p_W_tip)`` of every arm's tip frame (m)."""
        poses = self.body_poses(q)
        out = []
        for tip in self.tips:
            r_n, p_n = poses[tip.body]
            out.append((r_n @ tip.rotation, p_n + r_n @ tip.position))
        return out

    def _tip_transform(self, tip: _Tip, rotation_n: np.ndarray) -> np.ndarray:
        """Motion transform from link-n coordinates to the tip point in world axes."""
        return plucker(rotation_n, tip.position)

    def _point_jacobian(
        self, kin: _Kinematics, rotation: np.ndarray, body: int, point: np.ndarray
    ) -> np.ndarray:
        """``[omega; v_point]`` Jacobian (6 x nv, world axes) of a point fixed on ``body``.

        ``rotation`` is the body's world rotation, ``point`` the point in link coordinates.
        """
        jac = np.zeros((6, self.nv))
        x = plucker(rotation, point)
        i = body
        while i >= 0:  # x maps body-i motion vectors to the point, world axes
            jac[:, self.bodies[i].dofs] = x @ kin.s[i]
            x = x @ kin.x_up[i]
            i = self.bodies[i].parent
        return jac

    def tip_jacobian(self, q: object) -> np.ndarray:
        """``J`` (6 n_arms x nv): rows ``[omega; v_tip]`` per arm, world axes (rad/s, m/s).

        The velocity Jacobian (tip twist ``= J qd``); with rolling arms it differs from the
        derivative of the tip pose with respect to q (:meth:`tip_pose_jacobian`).
        """
        q_ = self._positions(q)
        kin = self._kinematics(q_)
        poses = self.body_poses(q_)
        jac = np.zeros((6 * len(self.tips), self.nv))
        for a, tip in enumerate(self.tips):
            jac[6 * a : 6 * a + 6] = self._point_jacobian(
                kin, poses[tip.body][0], tip.body, tip.position
            )
        return jac

    def tip_pose_jacobian(self, q: object) -> np.ndarray:
        """``d(tip pose)/dq`` (6 n_arms x nq): rows ``[dtheta; dp_tip]`` per arm, world axes.

        Column k is the tip's small rotation (rad, world axes: ``dR = skew(dtheta) R``) and
        displacement (m) per unit change of ``q[k]``, all other entries of q fixed. For a
        wheel the spin leaves its centre in place and the contact's (x, y) translate it
        (module doc). Equal to :meth:`tip_jacobian` when there are no rolling arms;
        always ``tip_jacobian(q) == tip_pose_jacobian(q) @ position_rate_map(q)``.
        """
        q_ = self._positions(q)
        kin = self._kinematics(q_)
        poses = self.body_poses(q_)
        jac = np.zeros((6 * len(self.tips), self.nq))
        for a, tip in enumerate(self.tips):
            rows = slice(6 * a, 6 * a + 6)
            x = plucker(poses[tip.body][0], tip.position)
            i = tip.body
            while i >= 0:  # x maps body-i motion vectors to the tip point, world axes
                body = self.bodies[i]
                s = kin.s[i]
                if body.kind == "rolling":
                    s = s.copy()
                    s[3:, 2] = 0.0  # the spin does not move the centre (fixed contact)
                if body.at_contact:  # (x, y) of G translate the whole arm
                    shift = np.vstack([np.zeros((3, 2)), poses[i][0].T[:, :2]])  # e_x, e_y
                    jac[rows, body.contact] = x @ shift
                jac[rows, body.dofs] = x @ s
                x = x @ kin.x_up[i]
                i = body.parent
        return jac

    def position_rate_map(self, q: object) -> np.ndarray:
        """``N(q)`` (nq x nv) with ``q_dot = N qd``: identity on the joints, then the contacts.

        A contact point moves with ``P_dot = R (e_c x rho_L) q3d`` (the wheel's spin rate
        times r along its rolling direction; see the module doc).
        """
        q_ = self._positions(q)
        out = np.zeros((self.nq, self.nv))
        out[: self.nv] = np.eye(self.nv)
        for i in self.wheels:
            body = self.bodies[i]
            rot, _, _, _, rho_l = _rolling_motion(body, q_, np.zeros(self.nv))
            p_dot = rot @ np.cross(_UNIT[body.sequence[2]], rho_l)  # per unit spin rate
            out[body.contact, body.dofs.start + 2] = p_dot[:2]
        return out

    def tire_forces(self, q: object, qd: object) -> np.ndarray:
        """Per wheel ``(n_wheels, 3)``: ``[T_tire, h, h_dot]`` (N, m, m/s), arm order.

        ``T_tire = -k (z - z0 - h) - c (zd - h_dot)`` is the tire joint's spring-damper
        force with the terrain ``h(x, y)`` under the contact lifting its ground end
        (``h_dot = grad h . G_dot``); a unilateral tire gives ``max(0, T)`` while
        ``z - h < z0``, else 0. All zero for an arm without a tire joint.
        """
        q_, qd_ = self._positions(q), self._vector(qd, "qd")
        shift, shift_rate = self._terrain_shift(q_, qd_)
        spring = self._spring_forces(q_, qd_, shift, shift_rate)
        out = np.zeros((self.n_wheels, 3))
        for k, arm in enumerate(self.rolling):
            if arm.tire >= 0:
                out[k] = spring[arm.tire], shift[arm.tire], shift_rate[arm.tire]
        return out

    def _terrain_shift(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(h, h_dot)`` per joint DOF (nv each): the terrain under each tire joint, else 0."""
        shift, rate = np.zeros(self.nv), np.zeros(self.nv)
        if not any(arm.terrain is not None for arm in self.rolling):
            return shift, rate
        g_dot = self.contact_rates(q, qd)
        for k, arm in enumerate(self.rolling):
            if arm.terrain is None or arm.tire < 0:
                continue
            x, y = q[self.bodies[arm.wheel].contact]
            h, h_x, h_y = arm.terrain(x, y)
            shift[arm.tire] = h
            rate[arm.tire] = h_x * g_dot[2 * k] + h_y * g_dot[2 * k + 1]
        return shift, rate

    def _spring_forces(
        self, q: np.ndarray, qd: np.ndarray, shift: np.ndarray, shift_rate: np.ndarray
    ) -> np.ndarray:
        """Joint springs and dampers (nv), their ground ends moved by ``shift`` (terrain)."""
        out = -self.stiffness * (q[: self.nv] - shift - self.rest) - self.damping * (
            qd - shift_rate
        )
        pressed = q[: self.nv] - shift < self.rest
        return np.where(self.unilateral, np.where(pressed, np.maximum(out, 0.0), 0.0), out)

    def _resistance_forces(self, qd: np.ndarray, spring: np.ndarray) -> np.ndarray:
        """Rolling resistance (nv): ``-f_r N r s / sqrt(s^2 + s_0^2)`` on every wheel's spin.

        ``N`` is the tire joint's spring-damper force ``spring[tire]`` (terrain and the
        unilateral law included), ``s`` the spin rate.
        """
        out = np.zeros(self.nv)
        for arm in self.rolling:
            if arm.resistance == 0.0 or arm.tire < 0:
                continue
            s = qd[arm.spin]
            r = self.bodies[arm.wheel].radius
            smooth = s / math.sqrt(s * s + arm.resistance_speed**2)
            out[arm.spin] -= arm.resistance * spring[arm.tire] * r * smooth
        return out

    def contact_rates(self, q: object, qd: object) -> np.ndarray:
        """``(x_dot, y_dot)`` of every contact point, arm order (2 n_wheels, m/s, world)."""
        return (self.position_rate_map(q) @ self._vector(qd, "qd"))[self.nv :]

    def position_rates(self, q: object, qd: object) -> np.ndarray:
        """``q_dot`` (nq): ``[qd; contact_rates(q, qd)]``, the configuration's time derivative."""
        return self.position_rate_map(q) @ self._vector(qd, "qd")

    def tip_velocities(self, q: object, qd: object) -> np.ndarray:
        """Tip twists ``(n_arms, 6)``: ``[omega; v_tip]`` in world axes (rad/s, m/s)."""
        q_, qd_ = self._positions(q), self._vector(qd, "qd")
        kin = self._kinematics(q_, qd_)
        poses = self.body_poses(q_)
        return np.array(
            [self._tip_transform(t, poses[t.body][0]) @ kin.v[t.body] for t in self.tips]
        ).reshape(len(self.tips), 6)

    def tip_bias_accelerations(self, q: object, qd: object) -> np.ndarray:
        """``Jdot qd`` per arm ``(n_arms, 6)``: tip accelerations at ``qdd = 0``, no gravity.

        Each row is ``[domega/dt; a_tip]`` in world axes (rad/s^2, m/s^2), with ``a_tip`` the
        classical (not spatial) acceleration of the tip point, so that the tip's
        ``[domega/dt; a_tip] = J qdd + Jdot qd`` exactly. Computed by the forward
        (velocity-product) pass of the RNEA, not by differencing.
        """
        q_, qd_ = self._positions(q), self._vector(qd, "qd")
        kin = self._kinematics(q_, qd_)
        acc: list[np.ndarray] = []
        for i, body in enumerate(self.bodies):
            a_parent = np.zeros(6) if body.parent < 0 else acc[body.parent]
            v_j = kin.s[i] @ qd_[body.dofs]
            acc.append(kin.x_up[i] @ a_parent + kin.c_j[i] + crm(kin.v[i]) @ v_j)
        poses = self.body_poses(q_)
        out = np.zeros((len(self.tips), 6))
        for a, tip in enumerate(self.tips):
            x = self._tip_transform(tip, poses[tip.body][0])
            spatial, twist = x @ acc[tip.body], x @ kin.v[tip.body]
            out[a, :3] = spatial[:3]
            out[a, 3:] = spatial[3:] + np.cross(twist[:3], twist[3:])  # spatial -> classical
        return out

    # ------------------------------------------------------------------ dynamics

    def _rnea(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, f_ext: list[np.ndarray] | None
    ) -> np.ndarray:
        """Featherstone's RNEA; ``f_ext[i]`` is the force on body i in link coordinates."""
        return self._rnea_wrenches(q, qd, qdd, f_ext)[0]

    def _rnea_wrenches(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        qdd: np.ndarray,
        f_ext: list[np.ndarray] | None,
        inertial: bool = True,
    ) -> tuple[np.ndarray, list[np.ndarray]]:
        """RNEA: generalized forces and the spatial force each joint passes to its body.

        ``forces[i]`` (link-i coordinates, about the link origin) is what the parent (the
        world for a base joint) applies to body i across joint i. ``inertial=False`` is the
        static pass: no inertia and no gravity, only ``f_ext`` (for self-stresses).
        """
        kin = self._kinematics(q, qd)
        a_world = np.concatenate([np.zeros(3), -self.gravity])
        acc: list[np.ndarray] = []
        forces: list[np.ndarray] = []
        for i, body in enumerate(self.bodies):
            a_parent = a_world if body.parent < 0 else acc[body.parent]
            v_j = kin.s[i] @ qd[body.dofs]
            a = kin.x_up[i] @ a_parent + kin.s[i] @ qdd[body.dofs] + kin.c_j[i]
            a = a + crm(kin.v[i]) @ v_j
            acc.append(a)
            f = body.inertia @ a + crf(kin.v[i]) @ body.inertia @ kin.v[i]
            if not inertial:
                f = np.zeros(6)
            forces.append(f if f_ext is None else f - f_ext[i])
        tau = np.zeros(self.nv)
        for i in reversed(range(len(self.bodies))):
            body = self.bodies[i]
            tau[body.dofs] = kin.s[i].T @ forces[i]
            if body.parent >= 0:
                forces[body.parent] = forces[body.parent] + kin.x_up[i].T @ forces[i]
        return tau, forces

    def mass_matrix(self, q: object) -> np.ndarray:
        """Joint-space inertia ``M(q)`` (nv x nv) by the CRBA (kg m^2, kg m, kg)."""
        kin = self._kinematics(self._positions(q))
        composite = [b.inertia.copy() for b in self.bodies]
        for i in reversed(range(len(self.bodies))):
            parent = self.bodies[i].parent
            if parent >= 0:
                composite[parent] += kin.x_up[i].T @ composite[i] @ kin.x_up[i]
        m = np.zeros((self.nv, self.nv))
        for i, body in enumerate(self.bodies):
            f = composite[i] @ kin.s[i]
            block = kin.s[i].T @ f
            m[body.dofs, body.dofs] = 0.5 * (block + block.T)  # exactly symmetric
            j = i
            while self.bodies[j].parent >= 0:
                f = kin.x_up[j].T @ f
                j = self.bodies[j].parent
                block = f.T @ kin.s[j]
                m[body.dofs, self.bodies[j].dofs] = block
                m[self.bodies[j].dofs, body.dofs] = block.T
        return m

    def bias_forces(self, q: object, qd: object) -> np.ndarray:
        """``C(q, qd)`` (nv): Coriolis, centrifugal and gravity forces (RNEA at qdd = 0)."""
        q_, qd_ = self._positions(q), self._vector(qd, "qd")
        return self._rnea(q_, qd_, np.zeros(self.nv), None)

    def _inputs(self, tau: object) -> np.ndarray:
        tau_ = np.asarray(tau, dtype=float).reshape(-1)
        if tau_.shape != (len(self.input_names),):
            raise ValueError(
                f"tau has {tau_.size} entries, expected {len(self.input_names)} "
                f"({', '.join(self.input_names) or 'none'})"
            )
        return tau_

    def _element_loads(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray
    ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per element: world points (n, 3), world forces on them (n, 3), Jacobians (n, 3, nv).

        ``n`` is the element's number of ends; a world end has a zero Jacobian.
        """
        if not self.elements:
            return []
        kin = self._kinematics(q)
        poses = self.body_poses(q)
        out = []
        for element in self.elements:
            points, jacs, axes = [], [], []
            for anchor in element.anchors:
                if anchor.body < 0:
                    points.append(anchor.point)
                    jacs.append(np.zeros((3, self.nv)))
                    axes.append(anchor.rotation)
                    continue
                r, p = poses[anchor.body]
                points.append(p + r @ anchor.point)
                jacs.append(self._point_jacobian(kin, r, anchor.body, anchor.point)[3:])
                axes.append(r @ anchor.rotation)
            if element.kind == "force":
                size = tau[element.input_index] if element.input_index >= 0 else element.magnitude
                direction = (
                    element.direction if element.world_frame else axes[0] @ element.direction
                )
                forces = [size * direction]
            else:
                delta = points[1] - points[0]
                length = float(np.linalg.norm(delta))
                u = delta / length if length > 0.0 else np.zeros(3)  # no line: no force
                d = length - element.free_length
                d_dot = float(u @ ((jacs[1] - jacs[0]) @ qd))
                tension = (
                    element.stiffness * d + element.cubic_stiffness * d**3 + element.damping * d_dot
                )
                forces = [tension * u, -tension * u]  # pulls the ends together
            out.append((np.array(points), np.array(forces), np.array(jacs)))
        return out

    def element_point_forces(
        self, q: object, qd: object, tau: object
    ) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """Per force element ``(name, points, forces)``, in the order of ``topology.forces``.

        ``points`` (n x 3, m) are its ends' world positions, ``forces`` (n x 3, N, world
        axes) what it applies there; n = 2 for springs and dampers, 1 for a force.
        """
        q_, qd_ = self._positions(q), self._vector(qd, "qd")
        loads = self._element_loads(q_, qd_, self._inputs(tau))
        return [(e.name, p, f) for e, (p, f, _) in zip(self.elements, loads, strict=True)]

    def element_forces(self, q: object, qd: object, tau: object) -> np.ndarray:
        """Generalized forces (nv) of all force elements: ``sum J_point^T f`` (N m or N)."""
        q_, qd_ = self._positions(q), self._vector(qd, "qd")
        out = np.zeros(self.nv)
        for _, forces, jacs in self._element_loads(q_, qd_, self._inputs(tau)):
            for f, jac in zip(forces, jacs, strict=True):
                out += jac.T @ f
        return out

    def element_potential(self, q: object) -> float:
        """Potential energy (J) of the force elements' springs: ``k d^2/2 + k3 d^4/4``."""
        q_ = self._positions(q)
        poses = self.body_poses(q_) if self.elements else []
        energy = 0.0
        for element in self.elements:
            if element.kind == "force":
                continue
            points = [
                a.point if a.body < 0 else poses[a.body][1] + poses[a.body][0] @ a.point
                for a in element.anchors
            ]
            d = float(np.linalg.norm(points[1] - points[0])) - element.free_length
            energy += 0.5 * element.stiffness * d**2 + 0.25 * element.cubic_stiffness * d**4
        return energy

    def joint_forces(self, q: object, qd: object, tau: object) -> np.ndarray:
        """``T`` (nv): inputs ``tau``, joint springs and dampers, and the force elements.

        With rolling arms: a tire joint's spring and damper ride on the terrain and the
        wheels' rolling resistance acts on their spins (module doc, "Rolling bases").

        ``tau`` holds ``topology.input_names``: the actuated DOF, then the input forces.
        """
        q_, qd_ = self._positions(q), self._vector(qd, "qd")
        tau_ = self._inputs(tau)
        spring = self._spring_forces(q_, qd_, *self._terrain_shift(q_, qd_))
        out = spring + self._resistance_forces(qd_, spring) + self.constant_torque
        out[list(self.actuated)] += tau_[: len(self.actuated)]
        for _, forces, jacs in self._element_loads(q_, qd_, tau_):
            for f, jac in zip(forces, jacs, strict=True):
                out += jac.T @ f
        return out

    def forward_dynamics(self, q: object, qd: object, tau: object) -> np.ndarray:
        """Joint accelerations ``qdd = M^-1 (T - C)`` (rad/s^2 or m/s^2)."""
        rhs = self.joint_forces(q, qd, tau) - self.bias_forces(q, qd)
        return np.linalg.solve(self.mass_matrix(q), rhs)

    def _tip_forces(self, q: np.ndarray, tip_wrenches: object) -> list[np.ndarray]:
        """Link-coordinate forces of the environment on the tip bodies (``-F_t``)."""
        wrenches = np.asarray(tip_wrenches, dtype=float).reshape(len(self.tips), 6)
        poses = self.body_poses(q)
        f_ext = [np.zeros(6) for _ in self.bodies]
        for tip, wrench in zip(self.tips, wrenches, strict=True):
            r_n, _ = poses[tip.body]
            x = self._tip_transform(tip, r_n)  # force transform tip(world axes) -> link: x.T
            f_ext[tip.body] = f_ext[tip.body] - x.T @ wrench
        return f_ext

    def inverse_dynamics(
        self, q: object, qd: object, qdd: object, tip_wrenches: object | None = None
    ) -> np.ndarray:
        """Generalized forces ``M qdd + C + J^T F_t`` (N m or N) by the RNEA.

        ``tip_wrenches`` (n_arms x 6, or flat) is ``F_t``: per arm ``[torque; force]`` at the
        tip point in world axes that the tip applies to its environment.
        """
        q_, qd_, qdd_ = self._positions(q), self._vector(qd, "qd"), self._vector(qdd, "qdd")
        f_ext = None if tip_wrenches is None else self._tip_forces(q_, tip_wrenches)
        return self._rnea(q_, qd_, qdd_, f_ext)

    def _element_body_forces(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray
    ) -> list[np.ndarray]:
        """The force elements' loads as spatial forces on the bodies, link coordinates."""
        f_ext = [np.zeros(6) for _ in self.bodies]
        if not self.elements:
            return f_ext
        poses = self.body_poses(q)
        for element, (points, forces, _) in zip(
            self.elements, self._element_loads(q, qd, tau), strict=True
        ):
            for anchor, point, force in zip(element.anchors, points, forces, strict=True):
                if anchor.body < 0:
                    continue
                r, p = poses[anchor.body]
                f_link = r.T @ force
                f_ext[anchor.body] = f_ext[anchor.body] + np.concatenate(
                    [np.cross(r.T @ (point - p), f_link), f_link]
                )
        return f_ext

    def _contact_rows(self, q: np.ndarray, forces: list[np.ndarray]) -> np.ndarray:
        """``(3, n_wheels)``: the force parts of the base joints' wrenches, heading frame.

        The base joint is the rolling arm's first (at the contact ``G``), the heading the
        wheel's.
        """
        poses = self.body_poses(q)
        out = np.zeros((3, self.n_wheels))
        for k, (i, arm) in enumerate(zip(self.wheels, self.rolling, strict=True)):
            world = poses[arm.first][0] @ forces[arm.first][3:]  # ground -> first link at G
            heading = q[self.bodies[i].dofs][0]
            c, s = math.cos(heading), math.sin(heading)
            out[:, k] = [c * world[0] + s * world[1], -s * world[0] + c * world[1], world[2]]
        return out

    def contact_forces_for_motion(
        self,
        q: object,
        qd: object,
        qdd: object,
        tau: object,
        tip_wrenches: object | None = None,
    ) -> np.ndarray:
        """Ground forces on the wheels ``(3, n_wheels)`` (N) for a given motion.

        Inverse dynamics (Newton-Euler of every wheel's subtree) at ``(q, qd, qdd)``,
        with the force elements (``tau`` holds their inputs) and the tip wrenches
        ``F_t`` (n_arms x 6, ``[torque; force]`` at the tip, world axes, applied by the tip
        to its environment, as in :meth:`inverse_dynamics`). Rows as
        :meth:`contact_forces`.
        """
        q_, qd_, qdd_ = self._positions(q), self._vector(qd, "qd"), self._vector(qdd, "qdd")
        f_ext = self._element_body_forces(q_, qd_, self._inputs(tau))
        if tip_wrenches is not None:
            f_tip = self._tip_forces(q_, tip_wrenches)
            f_ext = [a + b for a, b in zip(f_ext, f_tip, strict=True)]
        return self._contact_rows(q_, self._rnea_wrenches(q_, qd_, qdd_, f_ext)[1])

    def base_wrenches_for_motion(
        self,
        q: object,
        qd: object,
        qdd: object,
        tau: object,
        tip_wrenches: object | None = None,
    ) -> np.ndarray:
        """Per arm ``(6, n_arms)``: the wrench its base passes to its first link.

        ``[torque; force]`` (N m, N) about the first link's origin, world axes, by the
        Newton-Euler pass of :meth:`contact_forces_for_motion` (same arguments).
        """
        q_, qd_, qdd_ = self._positions(q), self._vector(qd, "qd"), self._vector(qdd, "qdd")
        f_ext = self._element_body_forces(q_, qd_, self._inputs(tau))
        if tip_wrenches is not None:
            f_tip = self._tip_forces(q_, tip_wrenches)
            f_ext = [a + b for a, b in zip(f_ext, f_tip, strict=True)]
        return self._base_rows(q_, self._rnea_wrenches(q_, qd_, qdd_, f_ext)[1])

    def _base_rows(self, q: np.ndarray, forces: list[np.ndarray]) -> np.ndarray:
        """``(6, n_arms)``: the first bodies' joint wrenches ``forces`` in world axes."""
        poses = self.body_poses(q)
        out = np.zeros((6, len(self.first_bodies)))
        for a, i in enumerate(self.first_bodies):
            r = poses[i][0]
            out[:3, a], out[3:, a] = r @ forces[i][:3], r @ forces[i][3:]
        return out

    def base_wrenches(self, q: object, qd: object, tau: object) -> np.ndarray:
        """:meth:`base_wrenches_for_motion` for the motion :meth:`forward_dynamics` gives."""
        return self.base_wrenches_for_motion(q, qd, self.forward_dynamics(q, qd, tau), tau)

    def contact_forces(self, q: object, qd: object, tau: object) -> np.ndarray:
        """Ground force on every wheel ``(3, n_wheels)`` (N) of the tree, arm order.

        Rows: the components along ``R_z(heading) x`` (longitudinal), ``R_z(heading) y``
        (lateral) and world z (normal) of the force the ground applies to the arm's first
        link at the contact ``G`` (the wheel, or the first tire link; ``heading`` is the
        wheel's), for the motion :meth:`forward_dynamics` gives (``R_z(heading) x`` is the
        rolling direction). Loads are not bodies of this tree (see the module doc); a
        rolling resistance (``damping`` on the contact, or ``rolling.resistance``) is a
        couple and not part of the force.
        """
        qdd = self.forward_dynamics(q, qd, tau)
        return self.contact_forces_for_motion(q, qd, qdd, tau)

    def energy(self, q: object, qd: object) -> tuple[float, float]:
        """``(kinetic, potential)`` in J; potential: gravity, joint and element springs.

        A tire spring's ground end sits on the terrain: ``k (z - z0 - h(x, y))^2 / 2``.
        """
        q_, qd_ = self._positions(q), self._vector(qd, "qd")
        kin = self._kinematics(q_, qd_)
        kinetic = sum(0.5 * v @ b.inertia @ v for v, b in zip(kin.v, self.bodies, strict=True))
        shift, _ = self._terrain_shift(q_, np.zeros(self.nv))
        stretch = q_[: self.nv] - shift - self.rest
        stretch = np.where(self.unilateral, np.minimum(stretch, 0.0), stretch)
        potential = 0.5 * float(np.sum(self.stiffness * stretch**2))
        for body, (r, p) in zip(self.bodies, self.body_poses(q_), strict=True):
            potential -= body.mass * float(self.gravity @ (p + r @ body.com))
        potential += self.element_potential(q_)
        return float(kinetic), potential
