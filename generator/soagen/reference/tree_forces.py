"""The tree reference's applied forces: joint springs, tires on a terrain, force elements.

Job: the generalized forces ``T`` (nv) that act on the joints besides inertia and gravity:
the inputs ``tau``, the joint springs and dampers (unilateral contact springs included),
the constant joint torques, a tire joint's spring-damper riding on the terrain ``h(x, y)``
under its contact, the rolling resistance on a wheel's spin, and the force elements
(springs, dampers, constant and input forces between points of links, loads or the world,
each point force entering as ``J_point^T f``); also the elements' potential and their
loads as spatial forces on the bodies (for the Newton-Euler reactions of
:mod:`soagen.reference.numeric`).

Units SI: N, N m (generalized forces per joint DOF), m, m/s; the element forces and
points in world axes, the body forces ``[n; f]`` in link coordinates about the link origin.
The tire, terrain and rolling-resistance laws: :mod:`soagen.reference.numeric`.
"""

from __future__ import annotations

import math

import numpy as np

from soagen.reference.tire_law import TireState, evaluate
from soagen.reference.tree_kinematics import TreeKinematics

__all__ = ["TreeForces"]


class TreeForces(TreeKinematics):
    """Applied forces of the tree (see the module doc)."""

    # ------------------------------------------------------------------ tires and terrain

    def tire_forces(self, q: object, qd: object) -> np.ndarray:
        """Per wheel ``(n_wheels, 3)``: ``[T_tire, h, h_dot]`` (N, m, m/s), arm order.

        ``T_tire = -k (z - z0 - h) - c (zd - h_dot)`` is the tire joint's spring-damper
        force with the terrain ``h(x, y)`` under the contact lifting its ground end
        (``h_dot = grad h . G_dot``; under a slip tire at ``G + A q_h``, moving at
        ``G_dot_rolling + A qd_h``); a unilateral tire gives ``max(0, T)`` while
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
        g_dot = self.rolling_rates(q, qd)  # a slip tire's sliding patch is not the point
        for k, arm in enumerate(self.rolling):
            if arm.terrain is None or arm.tire < 0:
                continue
            point, velocity = q[self.bodies[arm.wheel].contact], g_dot[2 * k : 2 * k + 2]
            if arm.law is not None:  # under the wheel's contact point G + A q_h
                springs = list(arm.law.springs)
                point = point + arm.law.axes @ q[springs]
                velocity = velocity + arm.law.axes @ qd[springs]
            h, h_x, h_y = arm.terrain(float(point[0]), float(point[1]))
            shift[arm.tire] = h
            rate[arm.tire] = h_x * velocity[0] + h_y * velocity[1]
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

    # ------------------------------------------------------------------ slip tires

    def rolling_rates(self, q: object, qd: object) -> np.ndarray:
        """The contact points' rolling rates ``G_dot`` (2 n_wheels), without any sliding."""
        return super().contact_rates(q, qd)

    def tire_states(self, q: object, qd: object) -> list[TireState | None]:
        """Per wheel (arm order) its slip law's :class:`TireState`, None without a law.

        ``N`` is the vertical tire joint's spring-damper force on the terrain.
        """
        q_, qd_ = self._positions(q), self._vector(qd, "qd")
        if not any(arm.law is not None for arm in self.rolling):
            return [None] * self.n_wheels
        normal = self.tire_forces(q_, qd_)[:, 0]
        rolling = self.rolling_rates(q_, qd_)
        out: list[TireState | None] = []
        for k, arm in enumerate(self.rolling):
            law = arm.law
            if law is None:
                out.append(None)
                continue
            dofs = list(law.springs)
            psi = float(q_[self.bodies[arm.wheel].dofs.start])
            p_roll = rolling[2 * k : 2 * k + 2]
            out.append(evaluate(law, psi, q_[dofs], qd_[dofs], p_roll, float(normal[k])))
        return out

    def contact_rates(self, q: object, qd: object) -> np.ndarray:
        """``G_dot`` of every contact (2 n_wheels, m/s, world): rolling plus sliding."""
        rates = self.rolling_rates(q, qd)
        for k, state in enumerate(self.tire_states(q, qd)):
            if state is not None:
                rates[2 * k : 2 * k + 2] += state.slide
        return rates

    def position_rates(self, q: object, qd: object) -> np.ndarray:
        """``q_dot`` (nq): ``N(q) qd``, a sliding patch moved from the springs to G.

        The springs' coordinates change at ``qd - A^T v_slide``, the contact's at
        ``G_dot_rolling + v_slide``: ``G + A q_h`` moves with the wheel.
        """
        out = super().position_rates(q, qd)
        for k, (arm, state) in enumerate(zip(self.rolling, self.tire_states(q, qd), strict=True)):
            if state is None or arm.law is None:
                continue
            out[list(arm.law.springs)] -= arm.law.axes.T @ state.slide
            out[self.nv + 2 * k : self.nv + 2 * k + 2] += state.slide
        return out

    def _slip_forces(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The slip laws' forces on their springs' coordinates (nv)."""
        out = np.zeros(self.nv)
        for arm, state in zip(self.rolling, self.tire_states(q, qd), strict=True):
            if state is not None and arm.law is not None:
                out[list(arm.law.springs)] += state.generalized
        return out

    # ------------------------------------------------------------------ force elements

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
        wheels' rolling resistance acts on their spins (:mod:`soagen.reference.numeric`,
        "Rolling bases").

        ``tau`` holds ``topology.input_names``: the actuated DOF, then the input forces.
        """
        q_, qd_ = self._positions(q), self._vector(qd, "qd")
        tau_ = self._inputs(tau)
        spring = self._spring_forces(q_, qd_, *self._terrain_shift(q_, qd_))
        out = spring + self._resistance_forces(qd_, spring) + self.constant_torque
        out += self._slip_forces(q_, qd_)
        out[list(self.actuated)] += tau_[: len(self.actuated)]
        for _, forces, jacs in self._element_loads(q_, qd_, tau_):
            for f, jac in zip(forces, jacs, strict=True):
                out += jac.T @ f
        return out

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
