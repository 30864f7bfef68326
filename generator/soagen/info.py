"""What ``soagen info`` reports: arms and joints, the closure and its partition, pseudo joints.

The DOF counts are those ``soagen generate`` writes to model.json (real joints and pseudo
joints apart); the closure is analysed by building the model, so its rank, redundant
rows, self-stress and partition are the generated model's own.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from soagen.model.topology import Topology

if TYPE_CHECKING:  # casadi and numpy load lazily: soagen --version starts fast
    import casadi as ca
    import numpy as np


def info_table(topology: Topology) -> str:
    """A text table of arms, links, joints and DOF."""
    rows = [("arm", "link", "joint", "type", "DOF", "coordinates", "actuated", "spring/damper")]
    for arm in topology.arms:
        for link in arm.links:
            j = link.joint
            passive = any(v != 0.0 for v in (*j.stiffness, *j.damping))
            rows.append(
                (
                    arm.name,
                    link.name,
                    j.name,
                    j.kind,
                    str(j.nv),
                    ", ".join(j.dof_names) or "-",
                    "yes" if j.actuated else "no",
                    "yes" if passive else "no",
                )
            )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    summary = (
        f"{topology.name}: {len(topology.arms)} arm(s), {len(topology.loads)} load(s), "
        f"{len(topology.state_dofs)} joint DOF"
        + (f" (+{len(topology.pseudo_dofs)} pseudo)" if topology.pseudo_dofs else "")
        + (
            f", {len(topology.contact_names) // 2} rolling contact(s)"
            if topology.contact_names
            else ""
        )
        + ("" if topology.closed else " (all independent: a tree)")
        + f", {len(topology.input_names)} input(s), "
        f"{len(topology.parameters)} parameter(s)"
    )
    return "\n".join([summary, "", *lines])


def closure_summary(topology: Topology) -> str:
    """Rank analysis of the closure rows, DOF counts, and kinematically deficient arms."""
    from soagen.codegen.emit import dof_counts
    from soagen.pipeline import build_checked

    built = build_checked(topology)
    report = built.closure
    assert report is not None
    dof = dof_counts(topology, report)
    lines = [
        f"closure: {report.n_rows} rows ({len(topology.pseudo_dofs)} pseudo-joint locks), "
        f"rank {report.rank} at consistent configurations",
        f"DOF: {dof['joints']} joints + {dof['pseudo']} pseudo; {dof['dependent']} dependent, "
        f"{dof['independent']} independent",
    ]
    if report.redundant:
        lines.append(
            f"redundant rows (indeterminate forces, self-stress): {', '.join(report.redundant)}"
        )
    if built.indeterminate:
        lines.append(f"indeterminate outputs (NaN): {', '.join(built.indeterminate)}")
    lines += deficient_arms(topology, built.functions)
    return "\n".join(lines)


def deficient_arms(topology: Topology, functions: Mapping[str, ca.Function]) -> list[str]:
    """Arms that lack tip directions the paper's per-arm method needs, with proposals.

    At a random configuration near zero: a direction no arm's tip can move in (the left
    null space of all the tip Jacobians together, e.g. out of the plane of a planar
    mechanism) is one the closure never needs (its rows are redundant). The others that
    an arm's real joints cannot reach (its own left null space, less those) each need a
    pseudo joint, less the pseudo joints the arm already has. Proposals are the unit axes
    of the arm's last link (angular: a revolute pseudo joint, linear: prismatic) nearest
    to those directions, ties taken in the order wx, wy, wz, vx, vy, vz.
    """
    import numpy as np

    p = [par.default for par in topology.parameters]
    q = np.random.default_rng(0).uniform(-0.3, 0.3, len(topology.position_names))
    J = functions["jacobian"](q, p).full()
    R_links = functions["kinematics"](q, np.zeros(len(topology.state_dofs)), p)[1].full()
    tips = [J[6 * i : 6 * i + 6] for i in range(len(topology.arms))]
    common = _left_null_space(np.hstack(tips))
    out, first = [], 0
    for arm, J_i in zip(topology.arms, tips, strict=True):
        last = first + len(arm.links) - 1
        first += len(arm.links)
        pseudo = sum(1 for link in arm.links if link.joint.kind == "pseudo")
        missing = _left_null_space(J_i)
        missing = _orthonormal(missing - common @ (common.T @ missing))
        needed = missing.shape[1] - pseudo
        if needed <= 0:
            continue
        R = R_links[:, 3 * last : 3 * last + 3]
        out.append(
            f"arm {arm.name!r} is kinematically deficient: its real joints cannot move its tip "
            f"in {missing.shape[1]} direction(s) the closure constrains, so the paper's per-arm "
            f"method needs {needed} more pseudo joint(s) there (it has {pseudo}); soagen's "
            "closure solve works without them. Proposals, in the last link's axes:"
        )
        for k, (motion, axis) in enumerate(_nearest_unit_axes(missing, R, needed)):
            out.append(
                f"  - {{name: {arm.name}_p{k + 1}, joint: {{type: pseudo, motion: {motion}, "
                f"axis: [{', '.join(f'{c:g}' for c in axis)}]}}, mass: 0}}"
            )
    return out


def _left_null_space(A: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Orthonormal columns spanning {y : A^T y = 0} (rank cut at ``tol`` relative)."""
    import numpy as np

    u, sv, _ = np.linalg.svd(A)
    rank = int((sv > tol * max(1.0, float(sv.max(initial=0.0)))).sum())
    return u[:, rank:]


def _orthonormal(V: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """An orthonormal basis of the columns of V (numerically zero ones dropped)."""
    import numpy as np

    if not V.size:
        return V
    u, sv, _ = np.linalg.svd(V, full_matrices=False)
    return u[:, : int((sv > tol).sum())]


def _nearest_unit_axes(
    S: np.ndarray, R: np.ndarray, count: int
) -> list[tuple[str, tuple[float, ...]]]:
    """``count`` link-frame unit axes with the largest projections on span(S), greedily.

    Each chosen axis' projection is removed before the next choice, so the proposals
    cover different directions; projections within 1e-7 tie and go in axis order.
    """
    import numpy as np

    from soagen.dynamics.analysis import first_of_largest

    candidates = []  # (motion, local axis, world 6-vector)
    for motion, block in (("revolute", 0), ("prismatic", 3)):
        for e in np.eye(3):
            world = np.zeros(6)
            world[block : block + 3] = R @ e
            candidates.append((motion, tuple(float(c) for c in e), world))
    chosen: list[tuple[str, tuple[float, ...]]] = []
    basis = S.copy()
    for _ in range(count):
        norms = {k: float(np.linalg.norm(basis.T @ c[2])) for k, c in enumerate(candidates)}
        k = first_of_largest(norms)
        motion, axis, world = candidates.pop(k)
        chosen.append((motion, axis))
        d = basis @ (basis.T @ world)
        if np.linalg.norm(d) > 1e-12:
            d = d / np.linalg.norm(d)
            basis = _orthonormal(basis - np.outer(d, d @ basis))
    return chosen
