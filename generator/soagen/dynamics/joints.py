"""Joint kinds: their motion, and their motion-axis columns of H, over the algebra.

Each kind gives, in its joint frame J (fixed in the parent link):
``rotation(q)`` R_JC of the link frame C, ``translation(q)`` of O_k from the joint-frame
origin, and ``axes(q)``: the angular and linear parts of H_k (3 x nv each), one column
per DOF. Column i of a multi-DOF joint is fixed in the frame reached after the rotations
of columns j < i; ``bias(q, qd)`` = H_dot qd (the joint's own part of a_k) relies on it.

Spherical joints are three intrinsic rotations (``sequence`` "abc": R = R_a(q1) R_b(q2)
R_c(q3)); their velocities are the angle rates. This is singular where the middle angle
makes the first and third axes parallel (q2 = +-pi/2 for a sequence of three distinct
axes, q2 = 0 or pi for a repeated outer axis such as zxz): choose the sequence so that
the mechanism's working range stays clear of it (for a wheel on the ground, zxy: heading,
lean, spin, singular only when the wheel lies flat).
"""

from __future__ import annotations

from dataclasses import dataclass

from soagen.dynamics.algebra import Algebra, Mat, Sym
from soagen.dynamics.spatial import ELEMENTARY, UNIT, cross, rot_axis
from soagen.model.topology import Joint


@dataclass(frozen=True)
class JointKind:
    """Motion of one joint (a topology :class:`~soagen.model.topology.Joint`)."""

    joint: Joint

    @property
    def nv(self) -> int:
        return self.joint.nv

    def rotation(self, alg: Algebra, q: Mat) -> Mat:
        return alg.eye(3)

    def translation(self, alg: Algebra, q: Mat) -> Mat:
        return alg.zeros(3, 1)

    def axes(self, alg: Algebra, q: Mat) -> tuple[Mat, Mat]:
        return alg.zeros(3, 0), alg.zeros(3, 0)

    def contact_rate(self, alg: Algebra, q: Mat, qd: Mat) -> Mat | None:
        """Velocity of a ground contact point this joint rolls on (joint frame); None here."""
        return None

    def bias(self, alg: Algebra, q: Mat, qd: Mat) -> Mat:
        """H_dot qd in the joint frame: the link's acceleration at qdd = 0, parent at rest.

        Angular: sum_{j<i} (h_j qd_j) x (h_i qd_i), since column i turns with the
        rotations j < i before it; linear: zero (the axes' linear parts are constant).
        """
        w_axes, _ = self.axes(alg, q)
        ang = alg.zeros(3, 1)
        for i in range(self.nv):
            for j in range(i):
                ang = ang + cross(alg, w_axes[:, j] * qd[j], w_axes[:, i] * qd[i])
        return alg.vertcat([ang, alg.zeros(3, 1)])


def _axis(alg: Algebra, axis: tuple[float, float, float]) -> Mat:
    return alg.matrix([[alg.constant(a)] for a in axis])


class Revolute(JointKind):
    """Rotation q (rad) about ``axis``; H_k = [h; 0]."""

    def rotation(self, alg: Algebra, q: Mat) -> Mat:
        return rot_axis(alg, self.joint.axis, q[0])

    def axes(self, alg: Algebra, q: Mat) -> tuple[Mat, Mat]:
        return _axis(alg, self.joint.axis), alg.zeros(3, 1)


class Prismatic(JointKind):
    """Translation q (m) along ``axis``; H_k = [0; h]."""

    def translation(self, alg: Algebra, q: Mat) -> Mat:
        return _axis(alg, self.joint.axis) * q[0]

    def axes(self, alg: Algebra, q: Mat) -> tuple[Mat, Mat]:
        return alg.zeros(3, 1), _axis(alg, self.joint.axis)


class Spherical(JointKind):
    """Three intrinsic rotations about the joint-frame axes of ``sequence`` (rad)."""

    def partial_rotations(self, alg: Algebra, q: Mat) -> list[Mat]:
        """[I, R_a, R_a R_b, R_a R_b R_c]: the frames each angle's axis is fixed in."""
        frames = [alg.eye(3)]
        for i, name in enumerate(self.joint.sequence):
            frames.append(frames[-1] @ ELEMENTARY[name](alg, q[i]))
        return frames

    def rotation(self, alg: Algebra, q: Mat) -> Mat:
        return self.partial_rotations(alg, q)[-1]

    def axes(self, alg: Algebra, q: Mat) -> tuple[Mat, Mat]:
        frames = self.partial_rotations(alg, q)
        cols = [frames[i] @ _axis(alg, UNIT[name]) for i, name in enumerate(self.joint.sequence)]
        return alg.horzcat(cols), alg.zeros(3, 3)


@dataclass(frozen=True)
class RollingContact(Spherical):
    """A wheel rolling without slip on the ground: 3 DOF about the contact point.

    Angles (``sequence`` zxy): heading about the ground normal z, camber about the wheel's
    forward axis x, spin about its axle y. The joint frame is the ground at the contact
    point P; the link frame is the wheel centre C = P + rho, rho = R_z R_x [0, 0, r] (only
    heading and camber turn it). The wheel's material point at P has zero velocity (the base
    velocity V_b- = 0), so V_C = [omega; omega x rho] and H = [h_i; h_i x rho]. The contact
    point itself moves on the ground at P_dot = (h_spin x rho) qd_spin (see
    :meth:`contact_rate`).
    """

    radius: Sym

    def rho(self, alg: Algebra, q: Mat) -> Mat:
        """The vector C - P from the contact point to the wheel centre, joint-frame axes (m)."""
        frames = self.partial_rotations(alg, q)
        return frames[2] @ alg.matrix([[0], [0], [self.radius]])

    def translation(self, alg: Algebra, q: Mat) -> Mat:
        return self.rho(alg, q)

    def axes(self, alg: Algebra, q: Mat) -> tuple[Mat, Mat]:
        w_axes, _ = super().axes(alg, q)
        rho = self.rho(alg, q)
        return w_axes, alg.horzcat([cross(alg, w_axes[:, i], rho) for i in range(3)])

    def bias(self, alg: Algebra, q: Mat, qd: Mat) -> Mat:
        """H_dot qd at C: [w_dot_bias; w_dot_bias x rho + omega x (omega_yoke x rho)].

        d/dt (omega x rho) with rho_dot = omega_yoke x rho, omega_yoke = h_1 qd_1 + h_2 qd_2
        (rho does not spin). Equivalently the contact's material point accelerates at
        -omega x (h_3 qd_3 x rho): r s^2 towards the centre for a wheel rolling straight.
        """
        w_axes, _ = super().axes(alg, q)
        ang = super().bias(alg, q, qd)[0:3, :]
        rho = self.rho(alg, q)
        omega = w_axes @ qd
        yoke = w_axes[:, 0:2] @ qd[0:2, :]
        lin = cross(alg, ang, rho) + cross(alg, omega, cross(alg, yoke, rho))
        return alg.vertcat([ang, lin])

    def contact_rate(self, alg: Algebra, q: Mat, qd: Mat) -> Mat:
        """P_dot = (h_spin x rho) qd_spin: velocity of the contact point on the ground (m/s).

        V_C - omega_yoke x rho: the wheel centre's velocity less the part from turning rho.
        """
        _, v_axes = self.axes(alg, q)
        return v_axes[:, 2:3] * qd[2]


class Fixed(JointKind):
    """No motion: link k is welded to link k-1 at the joint frame."""


class Pseudo(JointKind):
    """A revolute or prismatic joint (``motion``) held at zero (paper 000 §III-B).

    In the tree it moves like its ``motion``; its coordinate is fixed at zero and the
    constraint stage solves the torque that holds it there (the internal torque).
    """

    @property
    def model(self) -> JointKind:
        return (Revolute if self.joint.motion == "revolute" else Prismatic)(self.joint)

    def rotation(self, alg: Algebra, q: Mat) -> Mat:
        return self.model.rotation(alg, q)

    def translation(self, alg: Algebra, q: Mat) -> Mat:
        return self.model.translation(alg, q)

    def axes(self, alg: Algebra, q: Mat) -> tuple[Mat, Mat]:
        return self.model.axes(alg, q)


JOINT_KINDS: dict[str, type[JointKind]] = {
    "revolute": Revolute,
    "prismatic": Prismatic,
    "spherical": Spherical,
    "fixed": Fixed,
    "pseudo": Pseudo,
}


def joint_kind(joint: Joint, radius: Sym | None = None) -> JointKind:
    """The motion model of ``joint`` (its kind was validated by the topology stage).

    ``radius`` is the rolling contact's wheel radius, evaluated over the parameters.
    """
    if joint.kind == "rolling":
        assert radius is not None, "a rolling contact needs its radius"
        return RollingContact(joint, radius)
    return JOINT_KINDS[joint.kind](joint)
