"""The four-wheel vehicle's analyses: static state, modes, Ackermann curve and figure.

Run ``python examples/four_wheel_vehicle_report.py`` (after ``soagen generate
examples/four_wheel_vehicle.yaml``, i.e. with generated/four_wheel_vehicle) to print the
tables of docs/four_wheel_vehicle.md and draw docs/four_wheel_vehicle.png. Uses only the
generated model (soagen.runtime: model, linearize, scenario). The tests in
tests/test_four_wheel_vehicle.py check these results against hand calculations.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

from soagen.numerics import gauss_newton
from soagen.runtime.columns import euler_zyx
from soagen.runtime.integrate import ClosureProjection
from soagen.runtime.linearize import linearise, modes
from soagen.runtime.model import GeneratedModel, load_model
from soagen.runtime.scenario import run
from soagen.runtime.scenario_file import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "examples" / "scenarios"
WHEELS = ("fl", "fr", "rl", "rr")


def static_state(model: GeneratedModel) -> tuple[np.ndarray, list[float]]:
    """The state after scenario V1 (3 s settling), polished to qdd = 0 by Newton steps.

    Rolling resistance off (its smoothed sign is a damper that holds the wheels anyway).
    """
    scenario = load_scenario(SCENARIOS / "four_wheel_vehicle_V1.yaml", model)
    scenario = dataclasses.replace(scenario, parameters={"f_roll": 0.0})
    result = run(model, scenario)
    p = result.p
    n, u = model.info["sizes"]["q"], np.zeros(model.info["sizes"]["tau"])
    project = ClosureProjection(model.functions["closure"], p)
    x = result.trajectory.x[-1].copy()
    x[n:] = 0.0
    for _ in range(4):
        lin = linearise(model, x[:n], x[n:], u, p)
        ind = len(lin.rows)
        qdd = np.asarray(model.functions["fd"](x[:n], x[n:], u, p)).ravel()
        step = np.linalg.lstsq(lin.A[ind:, :ind], -qdd[lin.rows], rcond=1e-9)[0]
        x[: lin.N.shape[0]] += lin.N @ step
        x, _ = project(x)
    return x, p


def chassis_motion(model: GeneratedModel, q: np.ndarray, shape: np.ndarray, p: list[float]):  # type: ignore[no-untyped-def]
    """(x, y, z, roll, pitch, yaw) of the chassis per unit of a mode's joint shape."""

    def pose(qq: np.ndarray) -> np.ndarray:
        k = model.functions["kinematics"](q=qq, qd=np.zeros(len(shape)), p=p)
        yaw, pitch, roll = euler_zyx(np.asarray(k["R_loads"])[:, 0:3])
        return np.array([*np.asarray(k["p_loads"])[:, 0], roll, pitch, yaw])

    v = np.real(shape) if np.abs(shape.real).max() >= np.abs(shape.imag).max() else shape.imag
    dq = np.zeros(len(q))
    dq[: len(v)] = 1e-6 * v
    return (pose(q + dq) - pose(q - dq)) / 2e-6


def identified_modes(model: GeneratedModel, x: np.ndarray, p: list[float]) -> dict[str, float]:
    """Natural frequency (Hz) of the bounce, pitch, roll, sway and wheel-hop modes at x.

    Told apart by their shapes: the chassis' heave, pitch and roll per unit mode, and the
    tires' vertical deflection (wheel hop: tires move, the chassis nearly not).
    """
    n = model.info["sizes"]["q"]
    lin = linearise(model, x[:n], x[n:], np.zeros(model.info["sizes"]["tau"]), p)
    found: dict[str, float] = {}
    names = model.info["names"]["qd"]
    tire = [names.index(f"tire_z_{w}_d") for w in WHEELS]
    for mode in modes(lin):
        c = np.abs(chassis_motion(model, x[:n], mode.shape, p))
        hop = np.abs(mode.shape[tire])
        if hop.max() > 0.1 and c[2:5].max() < 0.05:
            key = "hop front" if hop[:2].max() > hop[2:].max() else "hop rear"
        elif c[3] > 0.3 and c[3] > c[4]:
            key = "roll" if mode.frequency < 3 else "sway"
        elif c[2] > c[4] and c[2] > 0.1:
            key = "bounce"
        elif c[4] > 0.1:
            key = "pitch"
        else:
            continue
        found.setdefault(key, mode.frequency)
    return found


def ackermann_curve(model: GeneratedModel, q_static: np.ndarray, p: list[float]):  # type: ignore[no-untyped-def]
    """(inner, outer) front wheel angles (rad) of the linkage in a left turn.

    The left kingpin angle steps up to 30 degrees; Gauss-Newton on the generated closure
    (its exact Jacobian; minimum-norm steps over every other joint, from the previous
    angle's solution) closes the loops again; the angles are relative to the chassis.
    """
    names = model.info["names"]["q"]
    fl, fr = names.index("steer_fl"), names.index("steer_fr")
    free = [i for i in range(len(model.info["names"]["qd"])) if i != fl]
    rj = ClosureProjection(model.functions["closure"], p).residual_and_jacobian
    qq, out = q_static.copy(), []

    def on_free(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        qq[free] = z
        r, J = (np.asarray(v) for v in rj(qq))
        return r.ravel(), J[:, free]

    for inner in np.radians(np.arange(0.5, 30.01, 0.5)):
        qq[fl] = inner
        qq[free], _, residual = gauss_newton(on_free, qq[free], 1e-12, 20)
        assert residual < 1e-10
        out.append((inner, qq[fr]))
    return np.array(out)


def figure(model: GeneratedModel, x: np.ndarray, p: list[float], path: Path) -> Path:
    """Top and side view of the arms, common objects, pseudo joints and platforms."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = model.info["sizes"]["q"]
    k = model.functions["kinematics"](q=x[:n], qd=x[n:], p=p)
    P, tips = np.asarray(k["p_links"]), np.asarray(k["p_tips"])
    links = [ln for arm in model.info["arms"] for ln in arm["links"]]
    where = {name: P[:, i] for i, name in enumerate(links)}
    fig, axes = plt.subplots(2, 1, figsize=(9, 8.5), gridspec_kw={"height_ratios": [2, 1]})
    colours = dict(zip([*WHEELS, "tie_rod", "steering_arm_fr"], plt.cm.tab10.colors, strict=False))
    for view, ax, (i, j) in (("top", axes[0], (0, 1)), ("side (left)", axes[1], (0, 2))):
        for a, arm in enumerate(model.info["arms"]):
            pts = np.array([*(where[ln] for ln in arm["links"]), tips[:, a]])
            name = arm["name"]
            support = {"tie_rod": "upright_fl", "steering_arm_fr": "upright_fr"}.get(name)
            if support:  # the steering arm: from the kingpin to the tie rod's joint
                pts = np.vstack([where[support], pts])
            if name in WHEELS:  # from the contact platform up to the chassis pivot
                xc, yc = (x[model.info["names"]["q"].index(f"{name}_contact_{c}")] for c in "xy")
                ground = np.array([xc, yc, 0.0])
                pts = np.vstack([ground, pts])
                ax.plot(ground[i], ground[j], "s", color="0.3", ms=9)  # terrain platform
            ax.plot(pts[:, i], pts[:, j], "-o", color=colours[name], ms=3, label=name)
            for ln, pt in zip(arm["links"], pts[-len(arm["links"]) :], strict=True):
                if ln.startswith("bearing_"):
                    ax.plot(pt[i], pt[j], "x", color="k", ms=8)  # pseudo joint
        chassis = np.asarray(k["p_loads"])[:, 0]
        ax.plot(chassis[i], chassis[j], "*", color="crimson", ms=16, label="chassis (load)")
        pivots = np.array([where[f"bearing_z_{w}"] for w in WHEELS])
        loop = pivots[[0, 1, 3, 2, 0]]
        ax.plot(loop[:, i], loop[:, j], ":", color="crimson")
        ax.set_title(view)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, loc="center left", ncol=2)
    axes[0].set_xlabel("x (m)")
    axes[0].set_ylabel("y (m)")
    axes[1].set_xlabel("x (m)")
    axes[1].set_ylabel("z (m)")
    fig.suptitle("four_wheel_vehicle at rest: arms (lines), terrain platforms (squares), "
                 "pseudo joints (x), chassis", fontsize=9)  # fmt: skip
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def main() -> int:
    model = load_model(ROOT / "generated" / "four_wheel_vehicle")
    x, p = static_state(model)
    n = model.info["sizes"]["q"]
    forces = np.asarray(model.functions["contact_forces"](x[:n], x[n:], np.zeros(5), p)[0])
    print("static normal forces (N):", dict(zip(WHEELS, np.round(forces[2], 3), strict=True)))
    print("modes (Hz):", {k: round(v, 3) for k, v in identified_modes(model, x, p).items()})
    curve = ackermann_curve(model, x[:n], p)
    ideal = np.arctan(1 / (1 / np.tan(curve[:, 0]) + 1.5 / 2.6))
    print("| inner (deg) | outer (deg) | Ackermann outer (deg) | error (deg) |")
    print("|---|---|---|---|")
    for (inner, outer), best in zip(curve, ideal, strict=True):
        if round(np.degrees(inner), 6) % 5 == 0 or round(np.degrees(inner), 6) in (1.0, 2.0):
            print(f"| {np.degrees(inner):.0f} | {np.degrees(outer):.3f} | {np.degrees(best):.3f}"
                  f" | {np.degrees(outer - best):+.3f} |")  # fmt: skip
    print("wrote", figure(model, x, p, ROOT / "docs" / "four_wheel_vehicle.png"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
