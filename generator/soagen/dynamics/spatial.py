"""Spatial vectors and operators of the seed papers, over :mod:`soagen.dynamics.algebra`.

Conventions (paper 000 §II-A, README §Notation): every vector is expressed in world
axes (the papers' basis-free form); a spatial velocity is V = [omega; v] with v the
velocity of the reference point O_k, a spatial force F = [tau; f] with the moment tau
about O_k, a spatial acceleration alpha = [omega_dot; v_dot] (v_dot the acceleration of
the point O_k).
"""

from __future__ import annotations

from collections.abc import Callable

from soagen.dynamics.algebra import Algebra, Mat, Sym


def skew(alg: Algebra, p: Mat) -> Mat:
    """The cross-product matrix p^ with p^ x = p x x (paper 000 §II-A: p^ = p x)."""
    return alg.matrix([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])


def cross(alg: Algebra, a: Mat, b: Mat) -> Mat:
    """Cross product a x b of two 3-vectors."""
    return alg.matrix(
        [[a[1] * b[2] - a[2] * b[1]], [a[2] * b[0] - a[0] * b[2]], [a[0] * b[1] - a[1] * b[0]]]
    )


def dot(a: Mat, b: Mat) -> Sym:
    """Dot product a . b of two 3-vectors."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def rot_x(alg: Algebra, q: Sym) -> Mat:
    """Rotation by q about x: columns are the rotated frame's axes in the original frame."""
    c, s = alg.functions()["cos"](q), alg.functions()["sin"](q)
    return alg.matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(alg: Algebra, q: Sym) -> Mat:
    """Rotation by q about y."""
    c, s = alg.functions()["cos"](q), alg.functions()["sin"](q)
    return alg.matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(alg: Algebra, q: Sym) -> Mat:
    """Rotation by q about z."""
    c, s = alg.functions()["cos"](q), alg.functions()["sin"](q)
    return alg.matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


ELEMENTARY = {"x": rot_x, "y": rot_y, "z": rot_z}
UNIT = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def rot_axis(alg: Algebra, axis: tuple[float, float, float], q: Sym) -> Mat:
    """Rotation by q about the unit ``axis``: R = I + sin q k^ + (1 - cos q) k^ k^ (Rodrigues)."""
    for name, unit in UNIT.items():
        if axis == unit:
            return ELEMENTARY[name](alg, q)
    k = alg.matrix([[alg.constant(a)] for a in axis])
    K = skew(alg, k)
    fns = alg.functions()
    return alg.eye(3) + fns["sin"](q) * K + (1 - fns["cos"](q)) * (K @ K)


def rpy(alg: Algebra, roll: Sym, pitch: Sym, yaw: Sym) -> Mat:
    """R = Rz(yaw) Ry(pitch) Rx(roll), the URDF convention."""
    return rot_z(alg, yaw) @ rot_y(alg, pitch) @ rot_x(alg, roll)


def phi(alg: Algebra, l: Mat) -> Mat:
    """Propagation operator phi_{k,k-1} = [[I, 0], [-l^, I]] for l = l_{k-1,k} (paper 000 §II-B).

    V_k = phi_{k,k-1} V_{k-1} moves a rigid-body velocity from O_{k-1} to O_k; its
    transpose moves a spatial force from O_k to O_{k-1}.
    """
    return alg.vertcat(
        [alg.horzcat([alg.eye(3), alg.zeros(3, 3)]), alg.horzcat([-skew(alg, l), alg.eye(3)])]
    )


def phi_times(alg: Algebra, l: Mat, V: Mat) -> Mat:
    """phi(l) V = [omega; v + omega x l] without forming the 6x6 operator."""
    if V.shape[1] != 1:
        return phi(alg, l) @ V
    w, v = V[0:3, :], V[3:6, :]
    return alg.vertcat([w, v + cross(alg, w, l)])


def phi_T_times(alg: Algebra, l: Mat, F: Mat) -> Mat:
    """phi(l)^T F = [tau + l x f; f]: a spatial force moved from O_k back to O_{k-1}."""
    if F.shape[1] != 1:
        return phi(alg, l).T @ F
    tau, f = F[0:3, :], F[3:6, :]
    return alg.vertcat([tau + cross(alg, l, f), f])


def phi_T_P_phi(alg: Algebra, l: Mat, P: Mat) -> Mat:
    """phi(l)^T P phi(l) for a symmetric 6x6 P = [[A, B], [B^T, C]], in closed form.

    With S = l^: [[A + S B^T - B S - S C S, B + S C], [(B + S C)^T, C]]; the upper-left
    block is symmetric, so only its upper triangle is formed (the articulated- and
    composite-body inertia recursions move P inward this way at every link).
    """
    A, B, C = P[0:3, 0:3], P[0:3, 3:6], P[3:6, 3:6]
    SBt = alg.horzcat([cross(alg, l, B[j, :].T) for j in range(3)])  # S B^T, column j
    SC = alg.horzcat([cross(alg, l, C[:, j]) for j in range(3)])
    SCS = alg.horzcat([cross(alg, l, -SC[j, :].T) for j in range(3)])  # S (C S), C S = -(S C)^T
    B2 = B + SC
    A2 = symmetric(alg, 3, lambda i, j: A[i, j] + SBt[i, j] + SBt[j, i] - SCS[i, j])
    return alg.vertcat([alg.horzcat([A2, B2]), alg.horzcat([B2.T, C])])


def symmetric(alg: Algebra, n: int, entry: Callable[[int, int], Sym]) -> Mat:
    """The symmetric n x n matrix whose upper triangle is entry(i, j), i <= j, mirrored."""
    rows: list[list[Sym]] = [[alg.constant(0.0)] * n for _ in range(n)]
    for i in range(n):
        for j in range(i, n):
            rows[i][j] = rows[j][i] = entry(i, j)
    return alg.matrix(rows)


def symmetric_difference(alg: Algebra, P: Mat, Q: Mat) -> Mat:
    """P - Q for matrices known to be symmetric: the upper triangle, mirrored."""
    return symmetric(alg, P.shape[0], lambda i, j: P[i, j] - Q[i, j])


def spatial_inertia(alg: Algebra, m: Sym, c: Mat, I_c: Mat) -> Mat:
    """M_k about O_k in world axes: [[I_c - m c^ c^, m c^], [-m c^, m I]].

    ``c`` is l_{k,c} from O_k to the centre of mass, ``I_c`` the inertia about the
    centre of mass, both in world axes (kg, m, kg m^2). -c^ c^ = |c|^2 I - c c^T is
    formed entry by entry (symmetric).
    """
    C = skew(alg, c)

    def rotational(i: int, j: int) -> Sym:  # I_c - m c^ c^, with -c^ c^ = |c|^2 I - c c^T
        return I_c[i, j] + m * (-c[i] * c[j] + (dot(c, c) if i == j else 0))

    return alg.vertcat(
        [alg.horzcat([symmetric(alg, 3, rotational), m * C]), alg.horzcat([-m * C, m * alg.eye(3)])]
    )


def bias_force(alg: Algebra, M_k: Mat, m: Sym, c: Mat, omega: Mat) -> Mat:
    """b_k = [omega x (I_k omega); m omega x (omega x l_{k,c})] (paper 000 eq. (3) terms).

    I_k is the rotational inertia about O_k (the upper-left block of M_k).
    """
    I_O = M_k[0:3, 0:3]
    return alg.vertcat(
        [cross(alg, omega, I_O @ omega), m * cross(alg, omega, cross(alg, omega, c))]
    )
