"""The generalised forces T of the joints: inputs, springs, dampers, terrain, rolling resistance.

Per joint DOF (N for prismatic, N m for revolute); unilateral springs act only while
pressed; a terrain h(x, y) lifts a tire spring's ground end by h at rate grad h . P_dot.
"""

from __future__ import annotations

from collections.abc import Mapping

from soagen.dynamics.algebra import Algebra, Mat, Sym, scalar
from soagen.dynamics.kinematics import TreeOperators
from soagen.model.expressions import value_and_gradient
from soagen.model.topology import (
    Joint,
    Rolling,
    Topology,
)


def terrain_lifts(
    alg: Algebra, tree: TreeOperators, env: Mapping[str, Sym]
) -> dict[str, tuple[Sym, Sym]]:
    """Tire joint name -> (h, h_dot): the terrain platform under each rolling contact.

    h = h(x, y) at the contact point (m) and h_dot = grad h . P_dot (m/s), the platform's
    vertical velocity V_s as the contact moves over the terrain (paper 001, V_s). Under a
    slip tire the platform sits under the wheel's contact point P' = G + d (the patch G
    lags it by the slip state d = sigma s) and moves with it: P_dot + A qd_h.
    """
    lifts: dict[str, tuple[Sym, Sym]] = {}
    for arm in tree.arms:
        rolling = arm.arm.rolling
        if rolling is None or not rolling.tire:
            continue
        assert arm.contact is not None
        P_dot = arm.links[rolling.wheel].P_dot
        assert P_dot is not None
        if rolling.terrain is None:
            lifts[rolling.tire] = (alg.constant(0.0), alg.constant(0.0))
            continue
        point, rate = arm.contact, P_dot
        if rolling.law is not None and rolling.wheel > 0:
            tire = arm.links[rolling.wheel - 1]  # P' = G + d: the wheel's contact point
            point, rate = tire.p[0:2, :], P_dot[0:2, :] + tire.V[3:5, :]
        xy = {"x": point[0], "y": point[1]}
        h, grad = value_and_gradient(rolling.terrain, env, xy, alg.functions(), alg.constant)
        lifts[rolling.tire] = (h, grad[0] * rate[0] + grad[1] * rate[1])
    return lifts


def spring_damper(
    alg: Algebra, joint: Joint, i: int, q: Sym, qd: Sym, env: Mapping[str, Sym]
) -> Sym:
    """The joint's spring and damper force on DOF i at (q, qd) (N m, N).

    -k (q - rest) - c qd; a unilateral joint pushes only, only while q < rest:
    max(0, -k (q - rest) - c qd) there, 0 elsewhere.
    """
    kk, q0 = scalar(alg, joint.stiffness[i], env), scalar(alg, joint.rest[i], env)
    spring = -kk * (q - q0) - scalar(alg, joint.damping[i], env) * qd
    if not joint.unilateral:
        return spring
    push = alg.if_positive(spring, spring, alg.constant(0.0))
    return alg.if_positive(q0 - q, push, alg.constant(0.0))


def rolling_resistance(
    alg: Algebra, rolling: Rolling, N: Sym, s: Sym, env: Mapping[str, Sym]
) -> Sym:
    """-f_r N r s / sqrt(s^2 + s_0^2): the torque against a wheel's spin s (N m)."""
    f_r, r = scalar(alg, rolling.resistance, env), scalar(alg, rolling.radius, env)
    s_0 = scalar(alg, rolling.resistance_speed, env)
    return -f_r * N * r * s / alg.functions()["sqrt"](s * s + s_0 * s_0)


def joint_forces(
    alg: Algebra,
    topology: Topology,
    q: Mat,
    qd: Mat,
    tau: Mat,
    env: Mapping[str, Sym],
    lifts: Mapping[str, tuple[Sym, Sym]] | None = None,
    slip_forces: Mapping[int, Sym] | None = None,
) -> Mat:
    """T: inputs tau, constant joint torques, joint springs and dampers (N m, N).

    ``lifts`` (from :func:`terrain_lifts`) moves each tire spring's ground end by the
    terrain: the spring and damper act on (q - h, qd - h_dot). A rolling base with a
    resistance adds its torque on the wheel's spin, from the tire's normal force. The
    horizontal springs of a slip-tired contact (``topology.slip_springs``) take their
    tire law's force ``slip_forces[dof]`` (:mod:`soagen.dynamics.tire_law`) instead of
    their own spring and damper.
    """
    lifts = lifts or {}
    slip_forces = slip_forces or {}
    replaced = topology.slip_springs
    T = [alg.constant(0.0) for _ in range(topology.nv)]
    for i, dof in enumerate(topology.actuated_dofs):
        T[dof] = T[dof] + tau[i]
    k = 0
    for arm in topology.arms:
        normal = alg.constant(0.0)
        for link in arm.links:
            joint = link.joint
            h, h_dot = lifts.get(joint.name, (0, 0))
            for i in range(joint.nv):
                if joint.name in replaced:
                    force = slip_forces[k]
                else:
                    force = spring_damper(alg, joint, i, q[k] - h, qd[k] - h_dot, env)
                if arm.rolling is not None and joint.name == arm.rolling.tire:
                    normal = force
                T[k] = T[k] + scalar(alg, joint.torque[i], env) + force
                k += 1
            if joint.kind == "rolling" and arm.rolling is not None and arm.rolling.resistance:
                spin = k - 1
                T[spin] = T[spin] + rolling_resistance(alg, arm.rolling, normal, qd[spin], env)
    return alg.matrix([[t] for t in T])
