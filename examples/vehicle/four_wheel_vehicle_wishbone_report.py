"""The wishbone vehicle's geometry: static state, bump steer, roll steer, Ackermann curve.

Run ``python examples/vehicle/four_wheel_vehicle_wishbone_report.py MODEL_FOLDER`` after
``soagen generate examples/vehicle/four_wheel_vehicle_wishbone.yaml --out MODEL_FOLDER``
(default folder: out/four_wheel_vehicle_wishbone) to print the tables of
docs/four_wheel_vehicle.md ("The wishbone vehicle"). Uses only the generated model
(soagen.runtime): the kinematic curves come from its closure function (the loops closed
by Gauss-Newton with its exact Jacobian) and its kinematics function (world poses of the
uprights and the chassis). tests/test_four_wheel_vehicle_wishbone.py checks them.

Angles of an upright relative to the chassis, R_rel = R_chassis^T R_upright =
Rz(toe) Ry(caster) Rx(camber) (ZYX Euler angles; toe > 0 turns the wheel's front to the
left, camber > 0 tips its top to the left, caster > 0 tips its top backwards... about y);
wheel travel = the upright's vertical displacement in the chassis frame (> 0: bump, the
wheel moves up).
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from soagen.numerics import gauss_newton
from soagen.runtime.columns import euler_zyx
from soagen.runtime.integrate import ClosureProjection
from soagen.runtime.model import GeneratedModel, load_model
from soagen.runtime.scenario import run
from soagen.runtime.scenario_file import load_scenario

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
SCENARIOS = HERE / "scenarios"
TOPOLOGY = HERE / "four_wheel_vehicle_wishbone.yaml"
WHEELS = ("fl", "fr", "rl", "rr")


def static_state(model: GeneratedModel) -> tuple[np.ndarray, list[float]]:
    """The state after scenario V1 (3 s settling; rolling resistance off), velocities zeroed.

    (No Newton polish as for the paper's vehicle: linearising this model's ode_ind, whose
    dependent solve is 50 x 50, takes minutes. After 3 s the bounce has decayed to ~1e-3
    of the drop, so loads are static to ~1e-4.)
    """
    scenario = load_scenario(SCENARIOS / "four_wheel_vehicle_wishbone_V1.yaml", model)
    scenario = dataclasses.replace(scenario, parameters={"f_roll": 0.0}, outputs={})
    result = run(model, scenario)
    n = model.info["sizes"]["q"]
    x = result.trajectory.x[-1].copy()
    x[n:] = 0.0
    x, _ = ClosureProjection(model.functions["closure"], result.p)(x)
    return x, result.p


def with_parameters(model: GeneratedModel, p: Sequence[float], **values: float) -> list[float]:
    """The parameter vector p with some entries replaced by name (e.g. L_upper=0.2)."""
    names = model.info["names"]["p"]
    out = list(p)
    for name, value in values.items():
        out[names.index(name)] = float(value)
    return out


@dataclasses.dataclass(frozen=True)
class CornerPose:
    """An upright relative to the chassis: travel (m, chassis z) and toe, caster, camber (rad)."""

    travel: float
    toe: float
    caster: float
    camber: float


def corner_poses(model: GeneratedModel, q: np.ndarray, p: Sequence[float]) -> dict[str, CornerPose]:
    """Every upright's pose in the chassis frame (travel is its origin's chassis-z coordinate)."""
    k = model.functions["kinematics"](q=q, qd=np.zeros(model.info["sizes"]["qd"]), p=p)
    P, R = np.asarray(k["p_links"]), np.asarray(k["R_links"])
    Pc, Rc = np.asarray(k["p_loads"])[:, 0], np.asarray(k["R_loads"])[:, 0:3]
    links = [ln for arm in model.info["arms"] for ln in arm["links"]]
    out = {}
    for w in WHEELS:
        i = links.index(f"upright_{w}")
        rel = Rc.T @ R[:, 3 * i : 3 * i + 3]
        toe, caster, camber = euler_zyx(rel)
        out[w] = CornerPose(float((Rc.T @ (P[:, i] - Pc))[2]), toe, caster, camber)
    return out


def closed_with(
    model: GeneratedModel, q_start: np.ndarray, p: Sequence[float], fixed: dict[str, float]
) -> np.ndarray:
    """Joint positions with the named joints at the given values, the loops closed again.

    Minimum-norm Gauss-Newton steps over every other joint (the contact points stay put)
    on the generated closure (its exact Jacobian), from ``q_start``.
    """
    names = model.info["names"]["q"]
    held = [names.index(j) for j in fixed]
    free = [i for i in range(len(model.info["names"]["qd"])) if i not in held]
    rj = ClosureProjection(model.functions["closure"], list(p)).residual_and_jacobian
    qq = q_start.copy()
    for j, value in fixed.items():
        qq[names.index(j)] = value

    def on_free(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        qq[free] = z
        r, J = (np.asarray(v) for v in rj(qq))
        return r.ravel(), J[:, free]

    qq[free], _, residual = gauss_newton(on_free, qq[free], 1e-12, 30)
    if not residual < 1e-10:
        raise RuntimeError(f"the loops do not close at {fixed} (residual {residual:.2e})")
    return qq


SUSPENSIONS = tuple(f"susp_{w}" for w in WHEELS)


def bump_curve(
    model: GeneratedModel, q_static: np.ndarray, p: Sequence[float], angles: np.ndarray
) -> dict[str, np.ndarray]:
    """Every corner's (travel - static, toe, caster, camber) with all four arms at each angle.

    The susp joints of the left and right wheels turn opposite ways for the same travel,
    so the left ones take -angle; the rack stays where it is. Rows: one per angle.
    """
    names = model.info["names"]["q"]
    base = {j: float(q_static[names.index(j)]) for j in (*SUSPENSIONS, "rack")}
    static = corner_poses(model, q_static, p)
    rows: dict[str, list[list[float]]] = {w: [] for w in WHEELS}
    q = q_static
    for a in angles:
        fixed = dict(base)
        for w in WHEELS:
            fixed[f"susp_{w}"] = base[f"susp_{w}"] + (-a if w[1] == "l" else a)
        q = closed_with(model, q, p, fixed)
        for w, pose in corner_poses(model, q, p).items():
            s = static[w]
            rows[w].append([pose.travel - s.travel, pose.toe - s.toe, pose.caster - s.caster,
                            pose.camber - s.camber])  # fmt: skip
    return {w: np.array(v) for w, v in rows.items()}


def roll_curve(
    model: GeneratedModel, q_static: np.ndarray, p: Sequence[float], angles: np.ndarray
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Body roll (rad, > 0 right side down) and each corner's toe change against it.

    Left wheels in bump and right ones in rebound by the same arm angle (the body rolls
    to the right relative to the wheels), the rack held; the roll angle is that of the
    chassis relative to the line through the front wheel centres.
    """
    names = model.info["names"]["q"]
    base = {j: float(q_static[names.index(j)]) for j in (*SUSPENSIONS, "rack")}
    static = corner_poses(model, q_static, p)
    roll, toe = [], {w: [] for w in WHEELS}
    q = q_static
    for a in angles:
        fixed = dict(base)
        for w in WHEELS:
            fixed[f"susp_{w}"] = base[f"susp_{w}"] - a
        q = closed_with(model, q, p, fixed)
        poses = corner_poses(model, q, p)
        dz = (poses["fl"].travel - static["fl"].travel) - (poses["fr"].travel - static["fr"].travel)
        roll.append(np.arctan2(dz, p[names_p(model).index("track")]))
        for w in WHEELS:
            toe[w].append(poses[w].toe - static[w].toe)
    return np.array(roll), {w: np.array(v) for w, v in toe.items()}


def names_p(model: GeneratedModel) -> list[str]:
    """The parameter names in the order of p."""
    return list(model.info["names"]["p"])


def ackermann_curve(
    model: GeneratedModel, q_static: np.ndarray, p: Sequence[float], racks: np.ndarray
) -> np.ndarray:
    """Rows (rack travel (m), left road-wheel angle, right road-wheel angle (rad)).

    The rack steps (> 0 steers left: the left wheel is the inner one), the suspensions
    held at their static angles; the angles are relative to the chassis.
    """
    names = model.info["names"]["q"]
    base = {j: float(q_static[names.index(j)]) for j in SUSPENSIONS}
    static = corner_poses(model, q_static, p)
    out, q = [], q_static
    for s in racks:
        q = closed_with(model, q, p, {**base, "rack": float(q_static[names.index("rack")] + s)})
        poses = corner_poses(model, q, p)
        out.append((s, poses["fl"].toe - static["fl"].toe, poses["fr"].toe - static["fr"].toe))
    return np.array(out)


def ackermann_outer(inner: np.ndarray, track: float, wheelbase: float) -> np.ndarray:
    """The outer wheel's Ackermann angle: cot(d_out) - cot(d_in) = track / wheelbase."""
    return np.arctan(1 / (1 / np.tan(inner) + track / wheelbase))


INNER_DEG = (1, 2, 5, 10, 15, 20, 25, 30)
"""Inner-wheel angles (deg) of the Ackermann table."""


def ackermann_table(
    curve: np.ndarray, track: float, wheelbase: float
) -> list[tuple[float, float, float]]:
    """(inner, outer, Ackermann outer) (rad) at INNER_DEG, interpolated along the curve."""
    inner = np.radians(np.array(INNER_DEG, dtype=float))
    outer = np.interp(inner, curve[:, 1], curve[:, 2])
    best = ackermann_outer(inner, track, wheelbase)
    return list(zip(inner, outer, best, strict=True))


def arm_angles(travel: float, length: float) -> np.ndarray:
    """Arm angles (rad) from -travel to +travel (m) of a wheel on an arm of ``length``."""
    top = float(np.arcsin(travel / length))
    return np.linspace(-top, top, 11)


def main(argv: list[str]) -> int:
    folder = Path(argv[1]) if len(argv) > 1 else ROOT / "out" / "four_wheel_vehicle_wishbone"
    model = load_model(folder)
    x, p = static_state(model)
    n = model.info["sizes"]["q"]
    forces = np.asarray(model.functions["contact_forces"](x[:n], x[n:], np.zeros(5), p)[0])
    print("static normal forces (N):", dict(zip(WHEELS, np.round(forces[2], 3), strict=True)))
    q = x[:n]
    names = model.info["names"]["q"]
    print("static arm angles (rad):", {j: f"{x[names.index(j)]:.2e}" for j in SUSPENSIONS})
    L = p[names_p(model).index("L_wb")]
    curve = bump_curve(model, q, p, arm_angles(0.055, L))
    print("| travel (mm) | toe fl (deg) | toe rl (deg) | caster fl (deg) | camber fl (deg) |")
    print("|---|---|---|---|---|")
    for row_f, row_r in zip(curve["fl"], curve["rl"], strict=True):
        d = np.degrees
        print(f"| {1e3 * row_f[0]:+.1f} | {d(row_f[1]):+.2e} | {d(row_r[1]):+.2e} | "
              f"{d(row_f[2]):+.2e} | {d(row_f[3]):+.2e} |")  # fmt: skip
    roll, toe = roll_curve(model, q, p, arm_angles(0.05, L))
    print("| body roll (deg) | toe fl (deg) | toe fr (deg) | toe rl (deg) | toe rr (deg) |")
    print("|---|---|---|---|---|")
    for k in range(len(roll)):
        print(f"| {np.degrees(roll[k]):+.3f} | "
              + " | ".join(f"{np.degrees(toe[w][k]):+.2e}" for w in WHEELS) + " |")  # fmt: skip
    track, wheelbase = (p[names_p(model).index(k)] for k in ("track", "a"))
    wheelbase += p[names_p(model).index("b")]
    ack = ackermann_curve(model, q, p, np.linspace(0.0, 0.08, 81)[1:])
    print("| inner (deg) | outer (deg) | Ackermann outer (deg) | error (deg) |")
    print("|---|---|---|---|")
    for inner, outer, best in ackermann_table(ack, track, wheelbase):
        print(f"| {np.degrees(inner):.0f} | {np.degrees(outer):.3f} | {np.degrees(best):.3f} | "
              f"{np.degrees(outer - best):+.3f} |")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
