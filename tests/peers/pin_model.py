"""A Pinocchio model of a soagen topology: the external reference for the numeric model.

Built directly from the parsed :class:`~soagen.model.topology.Topology` (it does not use
``soagen.reference.numeric``):

* revolute / prismatic joints -> ``JointModelRevoluteUnaligned`` / ``PrismaticUnaligned``
  with the topology's axis in the joint frame;
* spherical joints -> three ``JointModelRX/RY/RZ`` at the same point (the first two carry
  no body), so ``q`` and ``v`` are soagen's Euler angles and rates;
* fixed joints -> no Pinocchio joint: the link's inertia is appended to the parent joint
  (``appendBodyToJoint``) at the accumulated fixed placement, and following joints and
  the tip frame are placed relative to that parent joint.

Pinocchio orders spatial vectors ``[linear; angular]``; the helpers here return soagen's
``[angular; linear]`` order.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from soagen.model.expressions import evaluate_float
from soagen.model.topology import Link, Placement, Topology

_SPHERICAL_AXIS = {"x": pin.JointModelRX, "y": pin.JointModelRY, "z": pin.JointModelRZ}


def _f(value: object, env: Mapping[str, float]) -> float:
    return evaluate_float(value, env)  # type: ignore[arg-type]


def _vec(values: object, env: Mapping[str, float]) -> np.ndarray:
    return np.array([_f(v, env) for v in values], dtype=float)  # type: ignore[attr-defined]


def _rpy(rpy: np.ndarray) -> np.ndarray:
    # pin.rpy.rpyToMatrix(r, p, y) == Rz(y) Ry(p) Rx(r)
    return pin.rpy.rpyToMatrix(float(rpy[0]), float(rpy[1]), float(rpy[2]))


def _se3(rpy: object, position: object, env: Mapping[str, float]) -> pin.SE3:
    return pin.SE3(_rpy(_vec(rpy, env)), _vec(position, env))


def _placement(place: Placement, env: Mapping[str, float]) -> pin.SE3:
    return _se3(place.rpy, place.position, env)


@dataclass
class PinReference:
    """A Pinocchio model of a topology plus the bookkeeping to compare with soagen."""

    model: pin.Model
    tip_frames: list[int]
    link_frames: list[int]
    stiffness: np.ndarray
    rest: np.ndarray
    damping: np.ndarray
    actuated: tuple[int, ...]
    world_fixed_potential: float = 0.0  # gravity potential of links welded to the world
    data: pin.Data = field(init=False)

    def __post_init__(self) -> None:
        self.data = self.model.createData()

    # ------------------------------------------------------------------ quantities

    def joint_forces(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``T = S_u^T tau - K (q - rest) - D qd``."""
        out = -self.stiffness * (q - self.rest) - self.damping * qd
        for value, i in zip(tau, self.actuated, strict=True):
            out[i] += value
        return out

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``pin.crba`` (upper triangle only) symmetrized."""
        m = np.reshape(pin.crba(self.model, self.data, q), (self.model.nv, self.model.nv))
        return np.triu(m) + np.triu(m, 1).T

    def bias_forces(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """``pin.nonLinearEffects``: Coriolis, centrifugal and gravity."""
        return pin.nonLinearEffects(self.model, self.data, q, qd).copy()

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``pin.aba`` with the joint forces ``T``."""
        return pin.aba(self.model, self.data, q, qd, self.joint_forces(q, qd, tau)).copy()

    def tip_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Per arm ``[omega; v_tip]`` rows, LOCAL_WORLD_ALIGNED at the tip frame."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        blocks = []
        for fid in self.tip_frames:
            j = pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)
            j = np.reshape(j, (6, self.model.nv))  # eigenpy returns a 6x1 matrix as 1D
            blocks.append(np.vstack([j[3:], j[:3]]))
        return np.vstack(blocks)

    def inverse_dynamics(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, tip_wrenches: np.ndarray
    ) -> np.ndarray:
        """``pin.rnea`` with the environment's reaction ``-F_t`` on every tip frame."""
        pin.framesForwardKinematics(self.model, self.data, q)
        fext = pin.StdVec_Force()
        for _ in range(self.model.njoints):
            fext.append(pin.Force.Zero())
        for fid, wrench in zip(self.tip_frames, np.reshape(tip_wrenches, (-1, 6)), strict=True):
            frame = self.model.frames[fid]
            tip = self.data.oMf[fid]
            # F_t is [torque; force] at the tip point in world axes: to the tip frame ...
            local = pin.Force(tip.rotation.T @ wrench[3:], tip.rotation.T @ wrench[:3])
            # ... then to the parent joint frame, and negate (the environment pushes back)
            fext[frame.parentJoint] = fext[frame.parentJoint] - frame.placement.act(local)
        return pin.rnea(self.model, self.data, q, qd, qdd, fext).copy()

    def energy(self, q: np.ndarray, qd: np.ndarray) -> tuple[float, float]:
        """(kinetic, potential incl. springs and world-welded links), J."""
        kinetic = pin.computeKineticEnergy(self.model, self.data, q, qd)
        potential = pin.computePotentialEnergy(self.model, self.data, q)
        spring = 0.5 * float(np.sum(self.stiffness * (q - self.rest) ** 2))
        return float(kinetic), float(potential) + spring + self.world_fixed_potential

    def frame_poses(self, q: np.ndarray, frames: list[int]) -> list[tuple[np.ndarray, np.ndarray]]:
        """World ``(R, p)`` of the given frames."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return [
            (self.data.oMf[f].rotation.copy(), self.data.oMf[f].translation.copy()) for f in frames
        ]


class _Builder:
    """Adds a topology's arms to a Pinocchio model one link at a time."""

    def __init__(self, topology: Topology, env: Mapping[str, float]) -> None:
        self.env = env
        self.model = pin.Model()
        self.model.name = topology.name
        self.model.gravity = pin.Motion(_vec(topology.gravity, env), np.zeros(3))
        self.gravity = _vec(topology.gravity, env)
        self.tip_frames: list[int] = []
        self.link_frames: list[int] = []
        self.world_fixed_potential = 0.0
        self.parent = 0  # current parent joint id
        self.placement = pin.SE3.Identity()  # current link frame in the parent joint frame
        self.link_at: dict[str, tuple[int, pin.SE3]] = {}  # link -> (joint id, placement)

    def arm(
        self,
        arm_name: str,
        base: Placement,
        links: tuple[Link, ...],
        tip: Placement,
        base_body: str = "",
    ) -> None:
        """Add one arm; ``base_body`` names the link its base sits on ("" for the world)."""
        parent, on = self.link_at.get(base_body, (0, pin.SE3.Identity()))
        self.parent, self.placement = parent, on * _placement(base, self.env)
        for link in links:
            self.link(link)
        tip_placement = self.placement * _placement(tip, self.env)
        frame = pin.Frame(f"{arm_name}_tip", self.parent, tip_placement, pin.FrameType.OP_FRAME)
        self.tip_frames.append(self.model.addFrame(frame))

    def link(self, link: Link) -> None:
        joint_frame = self.placement * _se3(link.rpy, link.offset, self.env)
        kind = link.joint.kind
        if kind == "fixed":
            self.placement = joint_frame
        elif kind == "spherical":
            for i, axis in enumerate(link.joint.sequence):
                placement = joint_frame if i == 0 else pin.SE3.Identity()
                self.add_joint(_SPHERICAL_AXIS[axis](), placement, f"{link.joint.name}_{i + 1}")
        else:
            axis = np.array(link.joint.axis, dtype=float)
            joint_type = (
                pin.JointModelRevoluteUnaligned
                if kind == "revolute"
                else pin.JointModelPrismaticUnaligned
            )
            self.add_joint(joint_type(axis), joint_frame, link.joint.name)
        self.add_body(link)

    def add_joint(self, joint: object, placement: pin.SE3, name: str) -> None:
        self.parent = self.model.addJoint(self.parent, joint, placement, name)
        self.placement = pin.SE3.Identity()

    def add_body(self, link: Link) -> None:
        mass = _f(link.mass, self.env)
        com = _vec(link.com, self.env)
        inertia = np.array([[_f(v, self.env) for v in row] for row in link.inertia.rows()])
        body = pin.Inertia(mass, com, inertia)
        self.model.appendBodyToJoint(self.parent, body, self.placement)
        frame = pin.Frame(link.name, self.parent, self.placement, pin.FrameType.BODY)
        self.link_frames.append(self.model.addFrame(frame))
        self.link_at[link.name] = (self.parent, self.placement)
        if self.parent == 0:  # welded to the world: Pinocchio's energy ignores the universe
            p_com = self.placement.act(com)
            self.world_fixed_potential -= mass * float(self.gravity @ p_com)


def build_pin_reference(
    topology: Topology, params: Mapping[str, float] | None = None
) -> PinReference:
    """Build the Pinocchio model of ``topology`` with parameter overrides ``params``."""
    topology = topology.pseudo_joints_welded()  # pseudo joints are held at zero
    env = {**topology.parameter_defaults, **(params or {})}
    builder = _Builder(topology, env)
    for arm in topology.arms:
        builder.arm(arm.name, arm.base, arm.links, arm.tip, arm.base_body)
    joints = topology.joints
    return PinReference(
        model=builder.model,
        tip_frames=builder.tip_frames,
        link_frames=builder.link_frames,
        stiffness=np.array([_f(v, env) for j in joints for v in j.stiffness]),
        rest=np.array([_f(v, env) for j in joints for v in j.rest]),
        damping=np.array([_f(v, env) for j in joints for v in j.damping]),
        actuated=topology.actuated_dofs,
        world_fixed_potential=builder.world_fixed_potential,
    )


REVOLUTE_POINT_OFFSET = 0.1
"""Distance (m) along the hinge axis of a revolute grasp's second ``CONTACT_3D`` point."""


@dataclass
class PinClosedChain:
    """A Pinocchio loop-closure model of a topology with loads.

    ``reference`` is the tree with every load appended rigidly (a fixed placement) to the
    body of its first grasp's arm tip; every further grasp closes a loop between that
    grasp's tip frame (joint 1) and the grasp frame on the load (joint 2), by its type:

    * rigid: one ``CONTACT_6D`` constraint (``LOCAL``);
    * ball: one ``CONTACT_3D`` constraint (``LOCAL``): the two frame origins coincide;
    * revolute: two ``CONTACT_3D`` constraints, at the origins and at the points
      ``REVOLUTE_POINT_OFFSET`` along both frames' z axes: the points and the hinge axes
      coincide (6 rows for 5 constraints: one redundant row, so solve with ``mu > 0``).

    ``grasps[k]`` is the ``(load index, grasp index)`` of further grasp k, ``constraint_grasp``
    the index into ``grasps`` of every constraint model, ``grasp_tip_frames[k]`` the tip
    frame id of further grasp k.
    """

    reference: PinReference
    constraint_models: pin.StdVec_RigidConstraintModel
    grasps: list[tuple[int, int]]
    load_frames: list[int]
    constraint_grasp: list[int] = field(default_factory=list)
    grasp_tip_frames: list[int] = field(default_factory=list)
    data: pin.Data = field(init=False)  # its own Data: never shared with pin.aba & co
    constraint_datas: pin.StdVec_RigidConstraintData = field(init=False)

    def __post_init__(self) -> None:
        self.data = self.reference.model.createData()
        self.constraint_datas = pin.StdVec_RigidConstraintData()
        for cm in self.constraint_models:
            self.constraint_datas.append(cm.createData())
        pin.initConstraintDynamics(
            self.reference.model, self.data, self.constraint_models, self.constraint_datas
        )

    def forward_dynamics(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        tau: np.ndarray,
        mu: float = 0.0,
        max_iter: int = 1,
        accuracy: float = 1e-12,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``pin.constraintDynamics`` with the joint forces ``T``: ``(qdd, wrenches)``.

        ``wrenches[k]`` is further grasp k's wrench in soagen's convention: ``[torque;
        force]`` (N m, N) at the tip point in world axes, applied by the tip to the load,
        i.e. minus Pinocchio's ``lambda_c`` (the force on joint 1, ``[linear; angular]``
        (6D) or ``linear`` (3D) in LOCAL axes of the constraint frame), rotated to world
        axes and summed over the grasp's constraints (moments about the tip point).
        """
        model = self.reference.model
        settings = pin.ProximalSettings(accuracy, mu, max_iter)
        tau_j = self.reference.joint_forces(q, qd, tau)
        ddq = pin.constraintDynamics(
            model, self.data, q, qd, tau_j, self.constraint_models, self.constraint_datas, settings
        ).copy()
        lam = np.asarray(self.data.lambda_c, dtype=float).reshape(-1)
        pin.framesForwardKinematics(model, self.data, q)
        wrenches = np.zeros((len(self.grasps), 6))
        offset = 0
        for cm, k in zip(self.constraint_models, self.constraint_grasp, strict=True):
            size = 6 if cm.type == pin.ContactType.CONTACT_6D else 3
            lam_k = lam[offset : offset + size]
            offset += size
            o_m = self.data.oMi[cm.joint1_id] * cm.joint1_placement
            rot = o_m.rotation
            force = -rot @ lam_k[:3]
            lever = o_m.translation - self.data.oMf[self.grasp_tip_frames[k]].translation
            wrenches[k, 3:] += force
            wrenches[k, :3] += np.cross(lever, force)
            if size == 6:
                wrenches[k, :3] -= rot @ lam_k[3:]
        return ddq, wrenches


def build_pin_closed_chain(
    topology: Topology, params: Mapping[str, float] | None = None
) -> PinClosedChain:
    """Pinocchio loop-closure model of ``topology`` (see :class:`PinClosedChain`)."""
    topology = topology.pseudo_joints_welded()  # pseudo joints are held at zero
    env = {**topology.parameter_defaults, **(params or {})}
    builder = _Builder(topology, env)
    for arm in topology.arms:
        builder.arm(arm.name, arm.base, arm.links, arm.tip, arm.base_body)
    model = builder.model
    arm_index = {arm.name: a for a, arm in enumerate(topology.arms)}
    constraints = pin.StdVec_RigidConstraintModel()
    grasps: list[tuple[int, int]] = []
    constraint_grasp: list[int] = []
    grasp_tip_frames: list[int] = []
    load_frames: list[int] = []
    for l_index, load in enumerate(topology.loads):
        first = load.grasps[0]
        tip = model.frames[builder.tip_frames[arm_index[first.arm]]]
        # load frame L in the tip body's joint frame: (joint <- T1) (T1 <- L)
        placement_l = tip.placement * _se3(first.rpy, first.position, env).inverse()
        mass, com = _f(load.mass, env), _vec(load.com, env)
        inertia = np.array([[_f(v, env) for v in row] for row in load.inertia.rows()])
        model.appendBodyToJoint(tip.parentJoint, pin.Inertia(mass, com, inertia), placement_l)
        frame = pin.Frame(load.name, tip.parentJoint, placement_l, pin.FrameType.BODY)
        load_frames.append(model.addFrame(frame))
        if tip.parentJoint == 0:
            builder.world_fixed_potential -= mass * float(builder.gravity @ placement_l.act(com))
        for g_index, grasp in enumerate(load.grasps[1:], start=1):
            tip_frame = builder.tip_frames[arm_index[grasp.arm]]
            other = model.frames[tip_frame]
            placement_g = placement_l * _se3(grasp.rpy, grasp.position, env)
            kind = grasp.kind
            if kind == "rigid":
                points = [(pin.ContactType.CONTACT_6D, pin.SE3.Identity())]
            elif kind == "ball":
                points = [(pin.ContactType.CONTACT_3D, pin.SE3.Identity())]
            elif kind == "revolute":
                along_z = pin.SE3(np.eye(3), np.array([0.0, 0.0, REVOLUTE_POINT_OFFSET]))
                points = [
                    (pin.ContactType.CONTACT_3D, pin.SE3.Identity()),
                    (pin.ContactType.CONTACT_3D, along_z),
                ]
            else:
                raise ValueError(f"unknown grasp type {kind!r}")
            for contact, shift in points:
                constraints.append(
                    pin.RigidConstraintModel(
                        contact,
                        model,
                        other.parentJoint,
                        other.placement * shift,
                        tip.parentJoint,
                        placement_g * shift,
                        pin.ReferenceFrame.LOCAL,
                    )
                )
                constraint_grasp.append(len(grasps))
            grasps.append((l_index, g_index))
            grasp_tip_frames.append(tip_frame)
    joints = topology.joints
    reference = PinReference(
        model=model,
        tip_frames=builder.tip_frames,
        link_frames=builder.link_frames,
        stiffness=np.array([_f(v, env) for j in joints for v in j.stiffness]),
        rest=np.array([_f(v, env) for j in joints for v in j.rest]),
        damping=np.array([_f(v, env) for j in joints for v in j.damping]),
        actuated=topology.actuated_dofs,
        world_fixed_potential=builder.world_fixed_potential,
    )
    return PinClosedChain(
        reference, constraints, grasps, load_frames, constraint_grasp, grasp_tip_frames
    )


__all__ = [
    "REVOLUTE_POINT_OFFSET",
    "PinClosedChain",
    "PinReference",
    "build_pin_closed_chain",
    "build_pin_reference",
]
