"""Joint kinds: their motion, and their motion-axis columns of H, over the algebra.

Each kind gives, in its joint frame J (fixed in the parent link):
``rotation(q)`` R_JC of the link frame C, ``translation(q)`` of O_k from the joint-frame
origin, and ``axes(q)``: the angular and linear parts of H_k (3 x nv each), one column
per DOF. Column i of a multi-DOF joint is fixed in the frame reached after the rotations
of columns j < i; tree.py relies on that for the bias acceleration a_k.

Spherical joints are three intrinsic rotations (``sequence`` "abc": R = R_a(q1) R_b(q2)
R_c(q3)); their velocities are the angle rates. This is singular where the middle angle
makes the first and third axes parallel (q2 = +-pi/2 for a sequence of three distinct
axes, q2 = 0 or pi for a repeated outer axis such as zxz): choose the sequence so that
the mechanism's working range stays clear of it (for a wheel on the ground, zxy: heading,
lean, spin, singular only when the wheel lies flat).
"""

from __future__ import annotations

from dataclasses import dataclass

from soagen.algebra import Algebra, Mat
from soagen.spatial import ELEMENTARY, UNIT, rot_axis
from soagen.topology import Joint


@dataclass(frozen=True)
class JointKind:
    """Motion of one joint (a topology :class:`~soagen.topology.Joint`)."""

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


def joint_kind(joint: Joint) -> JointKind:
    """The motion model of ``joint`` (its kind was validated by the topology stage)."""
    return JOINT_KINDS[joint.kind](joint)
