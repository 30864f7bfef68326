"""The tree reference's kinematics: joint motions, link poses, Jacobians and rates.

Job: Featherstone's joint calculation (``jcalc``: the transform, motion subspace and
velocity-product term of each joint, the rolling contact's included) and, on top of the
bodies of :mod:`.bodies`, the per-configuration transforms and velocities
(:class:`Kinematics`), world poses of links and tips, the tip velocity and configuration
Jacobians, the rolling contacts' rates ``q_dot = N(q) qd`` and the tips' bias
accelerations ``Jdot qd``.

Units SI (rad, m, rad/s, m/s). Frames: spatial vectors of a body in its link frame
(``[omega; v]`` at the link origin, link axes); poses, Jacobians and tip quantities in world
axes (``[omega; v_tip]``). ``q`` is the full configuration (``nq``: the joints, then every
rolling contact's ``(x, y)``), ``qd`` the ``nv`` joint rates. Conventions and the
derivation of the rolling contact: :mod:`soagen.reference.numeric`, "Rolling bases".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from soagen.reference.bodies import Body, Tip, TreeBodies
from soagen.reference.spatial_np import UNIT, crm, plucker, rot_axis

__all__ = ["Kinematics", "TreeKinematics"]


@dataclass
class Kinematics:
    """Per-body transforms of one configuration (and, optionally, velocities)."""

    x_up: list[np.ndarray]  # motion transform parent frame -> link frame
    s: list[np.ndarray]  # motion subspace (6 x n_i) in link coordinates
    c_j: list[np.ndarray]  # velocity-product acceleration of the joint
    v: list[np.ndarray]  # spatial velocity of the link, link coordinates
    rho: list[np.ndarray]  # rolling contacts: centre minus contact point, link axes


# --------------------------------------------------------------------------- joints


def _spherical_motion(
    sequence: str, q: np.ndarray, qd: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rotation, angular subspace (3x3) and its time derivative times qd, link axes.

    With ``R = R_a(q1) R_b(q2) R_c(q3)`` the link angular velocity in link axes is
    ``R_c^T R_b^T e_a q1d + R_c^T e_b q2d + e_c q3d``.
    """
    ea, eb, ec = (UNIT[c] for c in sequence)
    ra, rb, rc = rot_axis(ea, q[0]), rot_axis(eb, q[1]), rot_axis(ec, q[2])
    col1 = rc.T @ rb.T @ ea
    col2 = rc.T @ eb
    s_ang = np.column_stack([col1, col2, ec])
    d_col1 = -np.cross(ec, col1) * qd[2] - rc.T @ np.cross(eb, rb.T @ ea) * qd[1]
    d_col2 = -np.cross(ec, col2) * qd[2]
    sdot_qd = d_col1 * qd[0] + d_col2 * qd[1]
    return ra @ rb @ rc, s_ang, sdot_qd


def _joint_motion(
    body: Body, q: np.ndarray, qd: np.ndarray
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


def _joint_pose(body: Body, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation and origin of the link frame in the joint frame (homogeneous form)."""
    if body.kind == "revolute":
        return rot_axis(body.axis, q[0]), np.zeros(3)
    if body.kind == "prismatic":
        return np.eye(3), body.axis * q[0]
    if body.kind == "spherical":
        rot = np.eye(3)
        for c, angle in zip(body.sequence, q, strict=True):
            rot = rot @ rot_axis(UNIT[c], angle)
        return rot, np.zeros(3)
    return np.eye(3), np.zeros(3)


def _contact_point(body: Body, q: np.ndarray) -> np.ndarray:
    """The ground contact ``G = (x, y, ground)`` (m, world) of a rolling arm's body."""
    return np.array([q[body.contact][0], q[body.contact][1], body.ground])


def _rolling_motion(
    body: Body, q: np.ndarray, qd: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A rolling contact: ``(R, rho, S, c_J, rho_L)`` (:mod:`soagen.reference.numeric`).

    ``q`` is the full configuration, ``qd`` the joint rates. ``R``: world rotation of the
    wheel (its parent, the world or a tire link, has world axes); ``rho``: the centre
    relative to the contact point ``P'`` (the parent's origin, or ``G``), world axes (m);
    ``S`` (6 x 3) and ``c_J`` in link coordinates (the joint's motion relative to the
    parent); ``rho_L`` the same as ``rho`` in link axes (m).
    """
    angles, rates = q[body.dofs], qd[body.dofs]
    rot, s_ang, sdot_qd = _spherical_motion(body.sequence, angles, rates)
    e_c = UNIT[body.sequence[2]]
    rho_l = rot_axis(e_c, angles[2]).T @ np.array([0.0, 0.0, body.radius])
    s = np.vstack([s_ang, np.cross(s_ang.T, rho_l).T])  # v = w x rho_L
    omega = s_ang @ rates
    rho_dot = -np.cross(e_c, rho_l) * rates[2]
    c_j = np.concatenate([sdot_qd, np.cross(sdot_qd, rho_l) + np.cross(omega, rho_dot)])
    return rot, rot @ rho_l, s, c_j, rho_l


# --------------------------------------------------------------------------- the layer


class TreeKinematics(TreeBodies):
    """Kinematics of the tree: poses, Jacobians and rates (see the module doc)."""

    # ------------------------------------------------------------------ kinematics

    def _kinematics(self, q: np.ndarray, qd: np.ndarray | None = None) -> Kinematics:
        """Compute transforms, subspaces and (if ``qd`` is given) velocities of every body."""
        qd_ = np.zeros(self.nv) if qd is None else qd
        kin = Kinematics([], [], [], [], [])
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

        A wheel's link frame is its centre ``C = P + rho`` (:mod:`soagen.reference.numeric`,
        "Rolling bases").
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

    def _tip_transform(self, tip: Tip, rotation_n: np.ndarray) -> np.ndarray:
        """Motion transform from link-n coordinates to the tip point in world axes."""
        return plucker(rotation_n, tip.position)

    def _point_jacobian(
        self, kin: Kinematics, rotation: np.ndarray, body: int, point: np.ndarray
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
        (:mod:`soagen.reference.numeric`). Equal to :meth:`tip_jacobian` when there are no
        rolling arms; always ``tip_jacobian(q) == tip_pose_jacobian(q) @ position_rate_map(q)``.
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
        times r along its rolling direction; see :mod:`soagen.reference.numeric`).
        """
        q_ = self._positions(q)
        out = np.zeros((self.nq, self.nv))
        out[: self.nv] = np.eye(self.nv)
        for i in self.wheels:
            body = self.bodies[i]
            rot, _, _, _, rho_l = _rolling_motion(body, q_, np.zeros(self.nv))
            p_dot = rot @ np.cross(UNIT[body.sequence[2]], rho_l)  # per unit spin rate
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
