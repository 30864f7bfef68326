"""Force elements: springs, dampers and point forces, as joint forces of the tree.

A world-axes force f applied at world point p of link k acts on joint j (inboard of k in
the same arm) as H_j^T [(p - p_j) x f; f] = H_j^T phi(p - p_j)^T [0; f] (the transposed
tip-Jacobian column, paper 000 eq. (5) with the point as the tip).

Spring-damper from point A to point B: d = |p_B - p_A| - L0, u = (p_B - p_A)/|p_B - p_A|,
tension t = k d + k3 d^3 + c u.(v_B - v_A); A is pulled by +t u, B by -t u;
potential k d^2 / 2 + k3 d^4 / 4.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from soagen.dynamics.algebra import Algebra, Mat, Sym, column, scalar
from soagen.dynamics.kinematics import TreeOperators
from soagen.dynamics.spatial import cross, dot
from soagen.model.topology import Attachment, ForceElement, Topology


@dataclass
class Point:
    """A body point at the symbolic state: world position and velocity; (arm, link) or None."""

    p: Mat
    v: Mat
    arm: int | None
    link: int | None
    R: Mat


def body_point(alg: Algebra, tree: TreeOperators, end: Attachment, env: Mapping[str, Sym]) -> Point:
    """Where ``end`` is: on a link, on a load (carried by its first grasp's arm), or fixed."""
    r = column(alg, end.point, env)
    if not end.body:
        return Point(r, alg.zeros(3, 1), None, None, alg.eye(3))
    for a, arm in enumerate(tree.arms):
        for k, op in enumerate(arm.links):
            if op.link.name == end.body:
                return _on_link(alg, tree, a, k, op.R, op.p, r)
    load = next(ld for ld in tree.loads if ld.load.name == end.body)
    arm = tree.arms[load.carrier]
    return _on_link(alg, tree, load.carrier, len(arm.links) - 1, load.R,
                    load.p, r)  # fmt: skip


def _on_link(alg: Algebra, tree: TreeOperators, a: int, k: int, R: Mat, origin: Mat,
             r: Mat) -> Point:  # fmt: skip
    op = tree.arms[a].links[k]
    p = origin + R @ r
    w, v_k = op.V[0:3, :], op.V[3:6, :]
    return Point(p, v_k + cross(alg, w, p - op.p), a, k, R)


def point_force_joint_forces(alg: Algebra, tree: TreeOperators, at: Point, f: Mat) -> Mat:
    """Joint forces (tree coordinates) of world force f at the body point ``at``."""
    T = alg.zeros(tree.nv, 1)
    if at.arm is None or at.link is None:
        return T
    for op in tree.chain(tree.arms[at.arm].links[at.link]):
        if op.H.shape[1]:
            T[op.dofs, :] = op.H.T @ alg.vertcat([cross(alg, at.p - op.p, f), f])
    return T


def element_point_forces(
    alg: Algebra, topology: Topology, tree: TreeOperators, tau: Mat, env: Mapping[str, Sym]
) -> list[tuple[Attachment, Point, Mat]]:
    """Every force element's world forces, with the attachment and body point each acts at.

    Inputs (``input: true``) are taken from tau after the actuated joints' entries.
    """
    out: list[tuple[Attachment, Point, Mat]] = []
    k_input = len(topology.actuated_dofs)
    for element in topology.forces:
        if element.kind == "force":
            at = body_point(alg, tree, element.ends[0], env)
            direction = column(alg, element.direction, env)
            direction = direction / alg.functions()["sqrt"](dot(direction, direction))
            if element.frame == "body":
                direction = at.R @ direction
            size = tau[k_input] if element.is_input else scalar(alg, element.magnitude, env)
            k_input += int(element.is_input)
            out.append((element.ends[0], at, size * direction))
            continue
        a, b = (body_point(alg, tree, end, env) for end in element.ends)
        t, u = _tension(alg, element, a, b, env)
        out += [(element.ends[0], a, t * u), (element.ends[1], b, -t * u)]
    return out


def element_joint_forces(
    alg: Algebra, topology: Topology, tree: TreeOperators, tau: Mat, env: Mapping[str, Sym]
) -> Mat:
    """Joint forces (tree coordinates) of every force element."""
    T = alg.zeros(tree.nv, 1)
    for _, at, f in element_point_forces(alg, topology, tree, tau, env):
        T = T + point_force_joint_forces(alg, tree, at, f)
    return T


def _extension(
    alg: Algebra, element: ForceElement, a: Point, b: Point, env: Mapping[str, Sym]
) -> tuple[Sym, Mat, Sym, Sym]:
    """(d, u, k, k3): extension beyond the free length, unit vector A -> B, spring rates."""
    d_vec = b.p - a.p
    length = alg.functions()["sqrt"](dot(d_vec, d_vec))
    d = length - scalar(alg, element.free_length, env)
    k, k3 = scalar(alg, element.stiffness, env), scalar(alg, element.cubic_stiffness, env)
    return d, d_vec / length, k, k3


def _tension(
    alg: Algebra, element: ForceElement, a: Point, b: Point, env: Mapping[str, Sym]
) -> tuple[Sym, Mat]:
    """Tension t = k d + k3 d^3 + c u.(v_B - v_A) and the direction u from A to B."""
    d, u, k, k3 = _extension(alg, element, a, b, env)
    c = scalar(alg, element.damping, env)
    return k * d + k3 * d * d * d + c * dot(u, b.v - a.v), u


def element_potential(
    alg: Algebra, topology: Topology, tree: TreeOperators, env: Mapping[str, Sym]
) -> Sym:
    """Potential energy of the springs, k d^2 / 2 + k3 d^4 / 4 (J)."""
    total = alg.constant(0.0)
    for element in topology.forces:
        if element.kind == "force":
            continue
        a, b = (body_point(alg, tree, end, env) for end in element.ends)
        d, _, k, k3 = _extension(alg, element, a, b, env)
        total = total + k * d * d / 2 + k3 * d * d * d * d / 4
    return total
