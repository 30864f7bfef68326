"""Plain-numpy numerical solution of a topology's tree dynamics (the reference model).

This module is an independent check on the symbolic pipeline: it shares only the parsed
:class:`~soagen.topology.Topology` with it and follows Featherstone, *Rigid Body Dynamics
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
An arm with ``arm.rolling`` has a wheel as its first link, joined to the world by a
*rolling contact* (joint kind ``rolling``; ``sequence`` "zxy", radius ``r``) with the
three angles heading ``q1`` (about world z), camber ``q2`` and spin ``q3`` (about the 2nd
and 3rd axes ``b`` = x, ``c`` = y of the sequence). The contact point ``P = (x, y, Z)``
on the ground z = Z is part of the configuration: ``q`` is the joint coordinates
(``nv`` of them) followed by ``(x, y)`` of every rolling contact in arm order
(``nq = nv + 2 n_wheels``, the topology's ``position_names``); ``qd`` and ``qdd`` are joint
rates only. Derived here (not taken from elsewhere):

* the link frame is the wheel centre ``C = P + rho``, ``rho = R_z(q1) R_b(q2) [0, 0, r]``,
  its axes ``R = R_z(q1) R_b(q2) R_c(q3)``; in link axes ``rho_L = R^T rho = R_c(q3)^T
  [0, 0, r]`` depends on the spin only;
* no slip: the wheel's material point at ``P`` (``-rho_L`` from the link origin) has zero
  velocity, so the link twist in link coordinates is ``[w; w x rho_L]``, ``w = A(q) qd``
  (``A``: the spherical joint's angular subspace), i.e. ``S = [A; -skew(rho_L) A]``;
* the link frame is body fixed and the parent is the (inertial) world, so the spatial
  acceleration in link coordinates is exactly ``S qdd + dS/dt qd``: ``c_J = [Adot qd;
  Adot qd x rho_L + w x rho_L_dot]`` with ``rho_L_dot = -(e_c x rho_L) q3d``. Its classical
  form gives the material contact point the acceleration ``-w x ((e_c q3d) x rho_L)``
  (``r s^2`` towards the centre when rolling straight at spin rate ``s``), not zero;
* the contact point moves on the ground with ``P_dot = v_C - rho_dot = R (e_c x rho_L) q3d``
  (:meth:`NumericModel.contact_rates`); ``q_dot = N(q) qd``
  (:meth:`NumericModel.position_rate_map`);
* a pose change at fixed contact: ``dC/dq_i = (A_i x rho_L)`` (link axes) for heading and
  camber, 0 for the spin, and ``dC/d(x, y) = e_x, e_y``: the configuration Jacobian
  :meth:`NumericModel.tip_pose_jacobian` (``tip_jacobian = tip_pose_jacobian N``).

The ground's contact force on a wheel (:meth:`NumericModel.contact_forces`) is the force
part of the spatial force the RNEA transmits across the rolling joint (world to wheel),
``R f[3:]``, in the heading frame: rows ``[R_z(q1) x; R_z(q1) y; world z]`` components.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from soagen.expressions import evaluate_float
from soagen.topology import Attachment, ForceElement, Link, Placement, Topology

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
    ground: float = 0.0  # rolling contacts: height of the ground plane (m, world z)
    contact: slice = field(default_factory=lambda: slice(0, 0))  # rolling: (x, y) in q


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


def _rolling_motion(
    body: _Body, q: np.ndarray, qd: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A rolling contact: ``(R, C, S, c_J, rho_L)`` (see the module doc, "Rolling bases").

    ``q`` is the full configuration (the contact point is ``q[body.contact]``), ``qd`` the
    joint rates. ``R``, ``C``: world rotation and centre of the wheel (m); ``S`` (6 x 3)
    and ``c_J`` in link coordinates; ``rho_L`` the centre relative to the contact point in
    link axes (m).
    """
    angles, rates = q[body.dofs], qd[body.dofs]
    rot, s_ang, sdot_qd = _spherical_motion(body.sequence, angles, rates)
    e_c = _UNIT[body.sequence[2]]
    rho_l = rot_axis(e_c, angles[2]).T @ np.array([0.0, 0.0, body.radius])
    contact = np.array([q[body.contact][0], q[body.contact][1], body.ground])
    centre = contact + rot @ rho_l
    s = np.vstack([s_ang, np.cross(s_ang.T, rho_l).T])  # v = w x rho_L
    omega = s_ang @ rates
    rho_dot = -np.cross(e_c, rho_l) * rates[2]
    c_j = np.concatenate([sdot_qd, np.cross(sdot_qd, rho_l) + np.cross(omega, rho_dot)])
    return rot, centre, s, c_j, rho_l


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
        for a, arm in enumerate(topology.arms):
            base_r, base_p = _placement(arm.base, env)
            for k, link in enumerate(arm.links):
                if k == 0:  # the base sits in the world or on a link of an earlier arm
                    parent = body_of[arm.base_body] if arm.base_body else -1
                else:
                    parent = len(self.bodies) - 1
                body_of[link.name] = len(self.bodies)
                self.bodies.append(self._make_body(link, parent, a, base_r, base_p, env, k == 0))
            tip_r, tip_p = _placement(arm.tip, env)
            self.tips.append(_Tip(len(self.bodies) - 1, tip_r, tip_p))
        self.wheels: tuple[int, ...] = tuple(
            i for i, b in enumerate(self.bodies) if b.kind == "rolling"
        )
        """Body indices of the rolling contacts (wheels), arm order."""
        self.n_wheels: int = len(self.wheels)
        self.nq: int = self.nv + 2 * self.n_wheels
        for k, i in enumerate(self.wheels):  # contacts follow the joints in q
            self.bodies[i] = replace(
                self.bodies[i], contact=slice(self.nv + 2 * k, self.nv + 2 * k + 2)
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
        first: bool,
    ) -> _Body:
        joint = link.joint
        r_tree = rpy_matrix(*_floats(link.rpy, env))
        p_tree = _floats(link.offset, env)
        if first:  # fold in the base placement (in the world or in the supporting link)
            r_tree, p_tree = base_r @ r_tree, base_p + base_r @ p_tree
        radius = ground = 0.0
        if joint.kind == "rolling":  # placed by the contact point: no tree transform
            arm_ = self.topology.arms[arm]
            if not first or arm_.rolling is None:
                raise ValueError(f"rolling contact {joint.name!r} is not an arm's base joint")
            if joint.sequence != "zxy":
                raise ValueError(f"rolling contact {joint.name!r}: sequence zxy")
            r_tree, p_tree = np.eye(3), np.zeros(3)
            radius = evaluate_float(joint.radius, env)
            ground = evaluate_float(arm_.rolling.ground, env)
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
                rot, centre, s, c_j, rho = _rolling_motion(body, q, qd_)
                x_up = plucker(rot.T, centre)  # world -> wheel centre frame
            else:
                x_j, s, c_j = _joint_motion(body, q[body.dofs], qd_[body.dofs])
                x_up, rho = x_j @ body.x_tree, np.zeros(3)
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
            if body.kind == "rolling":
                rot, centre, *_ = _rolling_motion(body, q_, np.zeros(self.nv))
                poses.append((rot, centre))
                continue
            r_p, p_p = (np.eye(3), np.zeros(3)) if body.parent < 0 else poses[body.parent]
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

        ``tau`` holds ``topology.input_names``: the actuated DOF, then the input forces.
        """
        q_, qd_ = self._positions(q), self._vector(qd, "qd")
        tau_ = self._inputs(tau)
        out = -self.stiffness * (q_[: self.nv] - self.rest) - self.damping * qd_
        pressed = q_[: self.nv] < self.rest
        out = np.where(self.unilateral, np.where(pressed, np.maximum(out, 0.0), 0.0), out)
        out = out + self.constant_torque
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
        """``(3, n_wheels)``: the force parts of the base joints' wrenches, heading frame."""
        poses = self.body_poses(q)
        out = np.zeros((3, self.n_wheels))
        for k, i in enumerate(self.wheels):
            world = poses[i][0] @ forces[i][3:]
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

    def contact_forces(self, q: object, qd: object, tau: object) -> np.ndarray:
        """Ground force on every wheel ``(3, n_wheels)`` (N) of the tree, arm order.

        Rows: the components along ``R_z(heading) x`` (longitudinal), ``R_z(heading) y``
        (lateral) and world z (normal) of the force the ground applies to the wheel at its
        contact point, for the motion :meth:`forward_dynamics` gives (``R_z(heading) x`` is
        the rolling direction). Loads are not bodies of this tree (see the module doc); a rolling
        resistance (``damping`` on the contact) is a couple and not part of the force.
        """
        qdd = self.forward_dynamics(q, qd, tau)
        return self.contact_forces_for_motion(q, qd, qdd, tau)

    def energy(self, q: object, qd: object) -> tuple[float, float]:
        """``(kinetic, potential)`` in J; potential: gravity, joint and element springs."""
        q_, qd_ = self._positions(q), self._vector(qd, "qd")
        kin = self._kinematics(q_, qd_)
        kinetic = sum(0.5 * v @ b.inertia @ v for v, b in zip(kin.v, self.bodies, strict=True))
        stretch = q_[: self.nv] - self.rest
        stretch = np.where(self.unilateral, np.minimum(stretch, 0.0), stretch)
        potential = 0.5 * float(np.sum(self.stiffness * stretch**2))
        for body, (r, p) in zip(self.bodies, self.body_poses(q_), strict=True):
            potential -= body.mass * float(self.gravity @ (p + r @ body.com))
        potential += self.element_potential(q_)
        return float(kinetic), potential
