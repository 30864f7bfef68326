"""The wishbone vehicle's geometry: static state, modes, bump steer, roll steer, Ackermann curve.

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
sys.path.insert(0, str(HERE.parent))  # the paper's vehicle's report: the same mode shapes
from four_wheel_vehicle_report import identified_modes  # noqa: E402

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


def lateral_acceleration(table: np.ndarray, mass: float) -> np.ndarray:
    """a_y (m/s^2) of the vehicle's centre of mass across the chassis heading.

    The tires' horizontal forces are the only horizontal external forces, so the sum of
    the contact forces (CSV columns contact_total_x, _y: world axes) over the total mass
    is the centre of mass's acceleration; turned into the chassis heading frame by its yaw.
    """
    yaw = table["load0_yaw"]
    total = -np.sin(yaw) * table["contact_total_x"] + np.cos(yaw) * table["contact_total_y"]
    return np.asarray(total / mass)


def centre_speed(table: np.ndarray) -> np.ndarray:
    """The chassis centre's speed over the ground (m/s), from its path."""
    t = table["t"]
    return np.hypot(np.gradient(table["load0_x"], t), np.gradient(table["load0_y"], t))


def sideslip(table: np.ndarray) -> np.ndarray:
    """The chassis' sideslip angle (rad): its path's direction less its heading."""
    t = table["t"]
    course = np.arctan2(np.gradient(table["load0_y"], t), np.gradient(table["load0_x"], t))
    return np.asarray(np.unwrap(course) - np.unwrap(table["load0_yaw"]))


def kingpin_moments(
    model: GeneratedModel, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, p: Sequence[float]
) -> dict[str, tuple[float, float]]:
    """Per front wheel: (trail (m), moment of its tire force about the kingpin (N m)).

    The kingpin is the upright's z axis through the wheel centre C; the tire force acts
    at the wheel's contact point P' (the lowest point of the rim: the tire_z link's
    origin). Trail = -(P' - C) . x_upright (> 0: P' behind the kingpin); moment > 0 turns
    the wheel to the left, about +z_upright.
    """
    k = model.functions["kinematics"](q=q, qd=qd, p=p)
    P, R = np.asarray(k["p_links"]), np.asarray(k["R_links"])
    forces = np.asarray(model.functions["contact_forces"](q, qd, tau, p)[0])
    links = [ln for arm in model.info["arms"] for ln in arm["links"]]
    out = {}
    for j, w in enumerate(WHEELS[:2]):
        i = links.index(f"upright_{w}")
        centre, upright = P[:, i], R[:, 3 * i : 3 * i + 3]
        arm = P[:, links.index(f"tire_z_{w}")] - centre
        moment = float(upright[:, 2] @ np.cross(arm, forces[:, j]))
        out[w] = (float(-upright[:, 0] @ arm), moment)
    return out


def understeer_gradient(
    table: np.ndarray, mass: float, wheelbase: float, low: float, high: float, g: float = 9.81
) -> float:
    """K_us (rad/g) of a ramp steer: the slope of d - L / R against a_y / g, low < a_y < high.

    d is the model's mean front road-wheel angle (output delta), L / R = L r / v the
    kinematic (Ackermann) angle of the path's curvature (yaw rate r, the centre's speed v):
    the linear bicycle model's d = L / R + K_us a_y / g, whatever the speed does.
    """
    a_y, v = lateral_acceleration(table, mass), centre_speed(table)
    r = np.gradient(np.unwrap(table["load0_yaw"]), table["t"])
    k = (a_y > low) & (a_y < high)
    return float(np.polyfit(a_y[k] / g, table["delta"][k] - wheelbase * r[k] / v[k], 1)[0])


def total_mass(model: GeneratedModel, p: Sequence[float]) -> float:
    """The vehicle's mass (kg): the sprung mass and four corners (wheel, upright, arms)."""
    v = dict(zip(names_p(model), p, strict=True))
    return v["m_chassis"] + 4 * (v["m_wheel"] + v["m_upright"] + v["m_lower"] + v["m_upper"])


def scenario_table(model: GeneratedModel, name: str, out: Path) -> np.ndarray:
    """Run scenario ``name`` (V1 ... V5) in full; its CSV (written under ``out``) as a table."""
    from soagen.runtime.outputs import describe, write_outputs

    scenario = load_scenario(SCENARIOS / f"four_wheel_vehicle_wishbone_{name}.yaml", model)
    result = run(model, scenario)
    csv_path, _ = write_outputs(result, out / name)
    print(describe(result, {"csv": csv_path}))
    return np.genfromtxt(csv_path, delimiter=",", names=True)


def energy_balance(model: GeneratedModel, duration: float) -> tuple[float, float, float]:
    """(max |E + W - E_0| / E_0, friction work (J), quadrature check) over ``duration``.

    15 m/s (V3's start) with the tires of the left front and right rear compressed more,
    the rack moved 10 mm and the left front arm swinging at 0.3 rad/s; no input, no
    dampers and no rolling resistance, so the only losses are the slip tires': P_slide
    (the friction work of the sliding patches, >= 0) and P_deflection (their spring power:
    the energy output leaves the slip springs' k d^2 / 2 out), from the generated
    tire_slip, integrated over the 1 ms outputs by the trapezoidal rule at steps h and 2h
    and Richardson's extrapolation (Simpson's rule on a uniform grid) (W); the quadrature
    check is that extrapolation's size over E_0.
    """
    scenario = load_scenario(SCENARIOS / "four_wheel_vehicle_wishbone_V3.yaml", model)
    q0 = dict(scenario.q0)
    q0.update({"tire_z_fl": -0.015, "tire_z_fr": -0.02, "tire_z_rr": -0.01, "rack": 0.01})
    qd0 = dict(scenario.qd0)
    qd0["susp_fl"] = 0.3
    off = {k: 0.0 for k in ("c_front", "c_rear", "c_tire_z", "c_tire_xy", "f_roll")}
    scenario = dataclasses.replace(scenario, duration=duration, rtol=1e-10, atol=1e-10,
                                   output_step=0.001, q0=q0, qd0=qd0, parameters=off,
                                   inputs={}, outputs={}, stop=None)  # fmt: skip
    result = run(model, scenario)
    t, xs = result.trajectory.t, result.trajectory.x
    if not np.isclose(t[-1], duration):
        raise RuntimeError(f"the run ended at {t[-1]} s, not {duration} s")
    n, p, F = model.info["sizes"]["q"], result.p, model.functions
    E = np.array([sum(float(e) for e in F["energy"](x[:n], x[n:], p)) for x in xs])
    slips = [F["tire_slip"](x[:n], x[n:], p) for x in xs]
    slide = np.array([float(np.sum(s[3].full())) for s in slips])
    power = slide + np.array([float(np.sum(s[4].full())) for s in slips])
    if slide.min() < 0:
        raise RuntimeError(f"negative friction power {slide.min()} W")
    even = np.arange(0, len(t), 2)
    fine = cumulative_trapezoid(power, t)[even]  # Richardson on h and 2h: Simpson's rule
    coarse = cumulative_trapezoid(power[even], t[even])
    W = fine + (fine - coarse) / 3
    friction = cumulative_trapezoid(slide, t)[-1]
    scale = abs(E[0])
    balance = float(np.abs(E[even] + W - E[0]).max() / scale)
    return balance, float(friction), float(np.abs(fine - coarse).max() / 3 / scale)


def cumulative_trapezoid(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The integral of y over t from t[0] to every t[k] by the trapezoidal rule."""
    return np.concatenate([[0.0], np.cumsum((y[:-1] + y[1:]) * np.diff(t) / 2)])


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
    found = identified_modes(model, x, p)
    print("modes at the static state (Hz):", {k: round(f, 3) for k, f in found.items()})
    if "--scenarios" in argv:
        scenarios(model, p, ROOT / "out" / "wishbone_report")
    return 0


def summary(table: np.ndarray, mass: float) -> str:
    """Peak |a_y|, LTR range, lowest load, largest roll and sideslip of a run."""
    from soagen.runtime.outputs import airborne_intervals

    t, a_y = table["t"], lateral_acceleration(table, mass)
    loads = {w: table[f"{w}_normal"] for w in WHEELS}
    lowest = min(loads, key=lambda w: float(loads[w].min()))
    off = {w: airborne_intervals(t, loads[w]) for w in WHEELS}
    return (f"peak |a_y| {np.abs(a_y).max():.3f} m/s^2 at {t[np.abs(a_y).argmax()]:.3f} s; "
            f"LTR {np.nanmin(table['LTR']):.4f} .. {np.nanmax(table['LTR']):.4f}; lowest load "
            f"{loads[lowest].min():.0f} N ({lowest}, {t[loads[lowest].argmin()]:.3f} s); "
            f"|roll| <= {np.abs(table['roll']).max():.4f} rad; |sideslip| <= "
            f"{np.degrees(np.abs(sideslip(table)[t > 0.1]).max()):.2f} deg; "
            f"off the ground: {({w: v for w, v in off.items() if v}) or 'none'}")  # fmt: skip


def scenarios(model: GeneratedModel, p: Sequence[float], out: Path) -> None:
    """The long runs outside CI: V2, V4 and V5 in full, the energy balance over 2 s."""
    mass = total_mass(model, p)
    wheelbase = sum(p[names_p(model).index(k)] for k in ("a", "b"))
    for name in ("V2", "V3", "V4"):
        print(name, summary(scenario_table(model, name, out), mass))
    table = scenario_table(model, "V5", out)
    a_y = lateral_acceleration(table, mass)
    k = int(np.argmax(a_y))
    print("V5", summary(table, mass))
    K = np.degrees(understeer_gradient(table, mass, wheelbase, 0.5, 2.5))
    d_ref, delta = (np.degrees(table[c][k]) for c in ("d_ref", "delta"))
    print(f"V5 understeer gradient {K:.3f} deg/g (0.5 < a_y < 2.5 m/s^2); limit a_y "
          f"{a_y[k]:.3f} m/s^2 at t = {table['t'][k]:.2f} s (d_ref {d_ref:.2f} deg, delta "
          f"{delta:.2f} deg)")  # fmt: skip
    print("| a_y (m/s^2) | delta (deg) | t (s) |")
    print("|---|---|---|")
    for target in (1, 2, 3, 4, 5, 6, 7, 7.5, 8):
        i = int(np.argmax(a_y >= target)) if (a_y >= target).any() else None
        if i is not None and i <= k:
            print(f"| {a_y[i]:.2f} | {np.degrees(table['delta'][i]):.3f} | {table['t'][i]:.2f} |")
    balance, friction, quadrature = energy_balance(model, 2.0)
    print(f"energy over 2 s: {balance:.2e} of E (friction work {friction:.2f} J, "
          f"quadrature {quadrature:.1e})")  # fmt: skip


if __name__ == "__main__":
    sys.exit(main(sys.argv))
