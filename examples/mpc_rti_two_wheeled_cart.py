"""Real-time MPC of the two-wheeled cart: SQP-RTI on the compiled stage functions, 50 Hz.

    soagen generate examples/two_wheeled_cart.yaml --out out/mpc/two_wheeled_cart --mpc-step 0.1
    python3 examples/mpc_rti_two_wheeled_cart.py [out/mpc/two_wheeled_cart] [--duration 5]

The task of ``mpc_two_wheeled_cart.py`` (IPOPT): balance the body (h = 0.2 m, an inverted
pendulum starting 0.2 rad from upright) while driving the axle midpoint to x = 1 m with
heading 0.5 rad, |tau| <= 4 N m per wheel; the plant is the full ``ode`` (x = [q; qd])
by RK4 at 2 ms. The controller runs at 50 Hz: one Gauss-Newton QP per sample
(``mpc_rti_core``) over N = 10 stages of the exported RK4 step of 0.1 s of ``ode_ind``
(1 s ahead, as the IPOPT example's 20 trapezoidal steps of 0.05 s), solved by HPIPM. The
least-squares cost is the IPOPT example's (x, heading, pitch, the independent rates; 1e-3
on the inputs) but for the last stage, weighted 50x instead of 10x (the tail's cost, so
that the cart settles within the 5 s); its residual is linear in the state, so the
Gauss-Newton Hessian is exact and formed once.
Uses nothing of soagen. Prints the final errors and the time per sample; saves a plot.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mpc_rti_core import RTI, ModelFolder, Residual, rk4_plant, summary

H = 0.2  # m, the body's centre of mass above the axle
TARGET_X, TARGET_HEADING = 1.0, 0.5  # m, rad
CONTROL_DT = 0.02  # s: 50 Hz
HORIZON = 10  # stages of the exported step (0.1 s): 1 s ahead
STEP = 0.1  # s, the step the controller is tuned for (--mpc-step)
PLANT_SUBSTEPS = 10  # RK4 steps of 2 ms per control interval
TAU_MAX = 4.0  # N m per wheel
START_ITERATIONS = 10  # SQP iterations at x0 before the loop starts; one per sample after
TERMINAL = 50.0  # the last stage weighs 50x (the IPOPT example: 10x; 50x settles faster)


def residual(model: ModelFolder) -> Residual:
    """Residual [x - 1, heading - 0.5, pitch, qd_ind, u], weighted as the IPOPT example."""
    nx, nu = model.nq + len(model.ind), 2
    x, u, ref = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("ref", 2)
    q = {n: x[i] for i, n in enumerate(model.q_names)}
    forward = (q["left_contact_x"] + q["right_contact_x"]) / 2
    pitch = q["wheel_left_spin"] - q["hub_left"]
    r = ca.vertcat(forward - ref[0], q["wheel_left_heading"] - ref[1], pitch, x[model.nq :], u)
    f = ca.Function("r", [x, u, ref], [r, ca.jacobian(r, ca.vertcat(x, u))])
    stage = np.array([20.0, 10.0, 5.0, *[0.05] * len(model.ind), *[1e-3] * nu])
    weights = np.tile(stage, (HORIZON + 1, 1))
    weights[0, :-nu] = 0.0  # the IPOPT example weighs the states of stages 1..N
    weights[-1, :-nu] *= TERMINAL
    weights[-1, -nu:] = 0.0  # no input at the terminal stage
    reference = np.tile([TARGET_X, TARGET_HEADING], (HORIZON + 1, 1))
    return Residual(f, weights, reference, linear=True)


def outputs(model: ModelFolder, x: np.ndarray) -> tuple[float, float, float]:
    """(axle-midpoint x (m), heading (rad), body pitch (rad)) of a full state."""
    i = {n: k for k, n in enumerate(model.q_names)}
    forward = (x[i["left_contact_x"]] + x[i["right_contact_x"]]) / 2
    return forward, x[i["wheel_left_heading"]], x[i["wheel_left_spin"]] - x[i["hub_left"]]


def run(
    folder: Path,
    duration: float,
    horizon: int = HORIZON,
    progress: bool = False,
    compiled: bool = True,
) -> tuple[dict[str, np.ndarray], RTI, ModelFolder]:
    """Closed loop for ``duration`` s: the log (t, x, heading, pitch, tau1, tau2, solve_s)."""
    model = ModelFolder(folder, compiled=compiled)
    if abs(model.h - STEP) > 1e-12:
        print(f"note: the folder's stage step is {model.h:g} s (tuned for {STEP:g} s)")
    res = residual(model)
    if horizon != HORIZON:
        res.weights = np.vstack([res.weights[:horizon], res.weights[-1:]])
        res.reference = res.reference[: horizon + 1]
    rti = RTI(model.step_jac, [H], horizon, res, [-TAU_MAX] * 2, [TAU_MAX] * 2, model.h, CONTROL_DT)
    plant = rk4_plant(model.ode(), [H], CONTROL_DT, PLANT_SUBSTEPS)
    x = np.zeros(model.nq + len(model.qd_names))
    i = {n: k for k, n in enumerate(model.q_names)}
    x[i["hub_left"]] = x[i["hub_right"]] = -0.2  # pitch 0.2 rad
    x[i["left_contact_y"]], x[i["right_contact_y"]] = 0.3, -0.3
    cold_start_s = rti.initialise(model.reduced(x), iterations=START_ITERATIONS)
    log: dict[str, list[float]] = {k: [] for k in ("t", "x", "heading", "pitch", "tau1", "tau2")}
    steps = round(duration / CONTROL_DT)
    for k in range(steps + 1):
        forward, heading, pitch = outputs(model, x)
        log["t"].append(k * CONTROL_DT)
        log["x"].append(forward)
        log["heading"].append(heading)
        log["pitch"].append(pitch)
        if k == steps:
            break
        u = rti.step(model.reduced(x))
        log["tau1"].append(float(u[0]))
        log["tau2"].append(float(u[1]))
        x = plant(x, u).full().ravel()
        if progress and (k + 1) % 50 == 0:
            print(f"  t = {(k + 1) * CONTROL_DT:.1f} s: x {forward:+.3f} m, heading "
                  f"{heading:+.3f} rad, pitch {pitch:+.3f} rad", flush=True)  # fmt: skip
    out = {k: np.array(v) for k, v in log.items()}
    out["solve_s"] = np.array(rti.stats.solve_s)
    out["cold_start_s"] = np.array(cold_start_s)
    return out, rti, model


def plot(log: dict[str, np.ndarray], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(8, 8.5), sharex=True)
    axes[0].plot(log["t"], log["x"], label="axle midpoint x (m)")
    axes[0].plot(log["t"], log["heading"], label="heading (rad)")
    axes[0].axhline(TARGET_X, ls=":", c="C0")
    axes[0].axhline(TARGET_HEADING, ls=":", c="C1")
    axes[1].plot(log["t"], log["pitch"], label="body pitch (rad)")
    axes[2].step(log["t"][:-1], log["tau1"], where="post", label="tau_1 (N m)")
    axes[2].step(log["t"][:-1], log["tau2"], where="post", label="tau_2 (N m)")
    axes[3].plot(log["t"][:-1], log["solve_s"] * 1e3, ".", ms=3, label="RTI time (ms)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", default="out/mpc/two_wheeled_cart")
    parser.add_argument("--duration", type=float, default=5.0, help="closed-loop time (s)")
    parser.add_argument("--horizon", type=int, default=HORIZON, help="stages")
    parser.add_argument("--plot", default="mpc_rti_two_wheeled_cart.png")
    args = parser.parse_args()
    log, rti, model = run(Path(args.folder), args.duration, args.horizon, progress=True)
    if model.compile_s:
        print(f"compiled lib{model.name}.so in {model.compile_s:.1f} s")
    print(f"after {log['t'][-1]:.2f} s: x error {abs(log['x'][-1] - TARGET_X) * 100:.4f} cm, "
          f"heading error {abs(log['heading'][-1] - TARGET_HEADING):.2e} rad, "
          f"pitch {abs(log['pitch'][-1]):.2e} rad")  # fmt: skip
    print(summary(rti.stats))
    print(f"cold start before the loop: {START_ITERATIONS} SQP iterations in "
          f"{float(log['cold_start_s']) * 1e3:.1f} ms")  # fmt: skip
    plot(log, Path(args.plot))
    print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
