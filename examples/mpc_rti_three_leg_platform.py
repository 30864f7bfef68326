r"""Real-time MPC of the 3-RPS platform tracking a heave-and-tilt motion: SQP-RTI, 25 Hz.

    soagen generate examples/three_leg_platform.yaml --mpc-step 0.05 \
        --out out/mpc/three_leg_platform
    python3 examples/mpc_rti_three_leg_platform.py [out/mpc/three_leg_platform] [--duration 4]

A closed chain: three legs (revolute at the base, actuated prismatic, spherical at the
platform) hold the 3 kg platform (15 joints, 12 closure rows, 3 DOF). The controller
predicts with the exported RK4 step of 0.05 s of ``ode_ind`` (x_ind = [q (15); the three
leg-length rates]) over N = 10 stages (0.5 s ahead) and commands the three leg forces
(|f| <= 100 N). Task: from rest at q = 0 (platform centre 0.5 m up, level), follow a
heave of 3 cm and a roll of 0.1 rad at 0.5 Hz, a quarter period apart (ramped in over
0.5 s). The least-squares residual (height and tilt errors, leg rates, forces) is
nonlinear in q; its Gauss-Newton Jacobian comes from the folder's ``kinematics`` function
(CasADi's virtual machine). The plant is the full ``ode`` (all 30 joint states) by RK4
at 2 ms. Uses nothing of soagen.

Why 25 Hz and 0.5 s: the reference moves at 0.5 Hz and the platform's closed-loop motions
are a few Hz, so 25 Hz samples the reference 50 times a period and the horizon covers a
quarter period; one RTI iteration (40 calls of the 18-state Jacobian of 275 000
operations, a QP of 10 stages with 3 inputs) takes 7-18 ms on this machine, so 50 Hz
(20 ms) would leave no margin and 25 Hz (40 ms) leaves half.

(examples/two_arms_box.yaml and three_arms_load.yaml hold their load with every arm at
full reach: q = 0 is their only assembly and a singular one, where the closure's
first-order mobility is not a finite motion; mpc_rti_two_arms_box.py uses a variant with
bent elbows; docs/mpc.md.)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mpc_rti_core import RTI, ModelFolder, Residual, rk4_plant, summary

CONTROL_DT = 0.04  # s: 25 Hz
HORIZON = 10  # stages of the exported step (0.05 s): 0.5 s ahead
PLANT_SUBSTEPS = 20  # RK4 steps of 2 ms per control interval
FORCE_MAX = 100.0  # N per leg
HEAVE, ROLL, FREQUENCY = 0.03, 0.1, 0.5  # m, rad, Hz
RAMP = 0.5  # s over which the motion's amplitude grows from 0
START_ITERATIONS = 10  # SQP iterations at x0 before the loop starts; one per sample after


def reference(t: np.ndarray | float) -> np.ndarray:
    """(height offset (m), roll about world x (rad)) at times ``t`` (s): rows."""
    t = np.atleast_1d(np.asarray(t, float))
    ramp = np.clip(t / RAMP, 0.0, 1.0)
    w = 2 * np.pi * FREQUENCY
    return np.stack([HEAVE * ramp * np.sin(w * t), ROLL * ramp * np.cos(w * t)], axis=1)


def residual(model: ModelFolder, p: list[float], centre: np.ndarray) -> Residual:
    """Residual [height error; roll, pitch errors; leg rates; leg forces] and weights."""
    nq, nv, nu = model.nq, len(model.ind), len(model.info["names"]["tau"])
    kinematics = model.load("kinematics").expand()
    x, u, ref = ca.SX.sym("x", nq + nv), ca.SX.sym("u", nu), ca.SX.sym("ref", 2)
    out = kinematics.call({"q": x[:nq], "qd": ca.SX.zeros(len(model.qd_names)), "p": p})
    c, s = ca.cos(ref[1]), ca.sin(ref[1])
    Rx = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    E = ca.mtimes(Rx.T, out["R_loads"])  # the platform's rotation from the reference
    tilt = 0.5 * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0])
    r = ca.vertcat(out["p_loads"][2] - centre[2] - ref[0], tilt, x[nq:], u)
    f = ca.Function("r", [x, u, ref], [r, ca.jacobian(r, ca.vertcat(x, u))])
    stage = np.array([1e5, 1e4, 1e4] + [1.0] * nv + [1e-4] * nu)
    weights = np.tile(stage, (HORIZON + 1, 1))
    weights[-1, :-nu] *= 5.0
    weights[-1, -nu:] = 0.0  # no input at the terminal stage
    return Residual(f, weights, np.zeros((HORIZON + 1, 2)))


def run(
    folder: Path,
    duration: float,
    horizon: int = HORIZON,
    progress: bool = False,
    compiled: bool = True,
) -> tuple[dict[str, np.ndarray], RTI, ModelFolder]:
    """Closed loop for ``duration`` s: times, platform height offset and roll, references."""
    model = ModelFolder(folder, compiled=compiled)
    p = [par["default"] for par in model.info["parameters"]]
    kin = model.load("kinematics")
    x = np.zeros(model.nq + len(model.qd_names))  # q = 0: the platform level at 0.5 m
    centre = np.asarray(kin(x[: model.nq], x[model.nq :], p)[5]).ravel()
    res = residual(model, p, centre)
    if horizon != HORIZON:
        res.weights = np.vstack([res.weights[:horizon], res.weights[-1:]])
        res.reference = res.reference[: horizon + 1]
    nu = len(model.info["names"]["tau"])
    bound = [FORCE_MAX] * nu
    rti = RTI(model.step_jac, p, horizon, res, [-b for b in bound], bound, model.h, CONTROL_DT)
    plant = rk4_plant(model.ode(), p, CONTROL_DT, PLANT_SUBSTEPS)
    closure = model.load("closure")
    res.reference[:] = reference(model.h * np.arange(horizon + 1))
    cold_start_s = rti.initialise(model.reduced(x), iterations=START_ITERATIONS)
    log: dict[str, list[object]] = {k: [] for k in ("t", "pose", "ref", "tau", "closure")}
    steps = round(duration / CONTROL_DT)
    for k in range(steps + 1):
        t = k * CONTROL_DT
        pose = kin(x[: model.nq], x[model.nq :], p)
        R = np.asarray(pose[6])
        log["t"].append(t)
        log["pose"].append([float(pose[5][2]) - centre[2], float(np.arctan2(R[2, 1], R[2, 2]))])
        log["ref"].append(reference(t)[0])
        log["closure"].append(float(np.max(np.abs(np.asarray(closure(x[: model.nq], p)[0])))))
        if k == steps:
            break
        res.reference[:] = reference(t + model.h * np.arange(horizon + 1))
        u = rti.step(model.reduced(x))
        log["tau"].append(u)
        x = plant(x, u).full().ravel()
        if progress and (k + 1) % 50 == 0:
            e = np.abs(np.array(log["pose"][-1]) - log["ref"][-1])
            print(f"  t = {t:.1f} s: height error {e[0] * 1e3:.2f} mm, roll error "
                  f"{e[1]:.1e} rad", flush=True)  # fmt: skip
    out = {k: np.array(v) for k, v in log.items()}
    out["solve_s"] = np.array(rti.stats.solve_s)
    out["cold_start_s"] = np.array(cold_start_s)
    return out, rti, model


def tracking_errors(log: dict[str, np.ndarray], after: float = 1.0) -> tuple[float, float]:
    """Largest height error (m) and roll error (rad) after ``after`` s (NaN propagates)."""
    keep = log["t"] >= after
    e = np.abs(log["pose"][keep] - log["ref"][keep])
    return float(np.max(e[:, 0])), float(np.max(e[:, 1]))


def plot(log: dict[str, np.ndarray], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    axes[0].plot(log["t"], log["pose"][:, 0] * 1e3, label="height offset (mm)")
    axes[0].plot(log["t"], log["ref"][:, 0] * 1e3, ":", label="reference")
    axes[0].plot(log["t"], log["pose"][:, 1] * 1e2, label="roll (0.01 rad)")
    axes[0].plot(log["t"], log["ref"][:, 1] * 1e2, ":", label="reference")
    axes[1].plot(log["t"][:-1], log["tau"], lw=0.8)
    axes[1].set_ylabel("leg force (N)")
    axes[2].plot(log["t"][:-1], log["solve_s"] * 1e3, ".", ms=3, label="RTI time (ms)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[2].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", default="out/mpc/three_leg_platform")
    parser.add_argument("--duration", type=float, default=4.0, help="closed-loop time (s)")
    parser.add_argument("--horizon", type=int, default=HORIZON, help="stages")
    parser.add_argument("--plot", default="mpc_rti_three_leg_platform.png")
    parser.add_argument("--vm", action="store_true", help="CasADi's virtual machine, no gcc")
    args = parser.parse_args()
    log, rti, model = run(Path(args.folder), args.duration, args.horizon, True, not args.vm)
    if model.compile_s:
        print(f"compiled lib{model.name}.so in {model.compile_s:.1f} s")
    height, roll = tracking_errors(log)
    print(f"after 1 s: largest height error {height * 1e3:.3f} mm, roll error {roll:.1e} rad; "
          f"closure residual at the end {log['closure'][-1]:.1e}")  # fmt: skip
    print(summary(rti.stats))
    print(f"cold start before the loop: {START_ITERATIONS} SQP iterations in "
          f"{float(log['cold_start_s']) * 1e3:.1f} ms")  # fmt: skip
    plot(log, Path(args.plot))
    print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
