r"""Real-time MPC of two arms carrying a box along a lift-and-shift path: SQP-RTI, 20 Hz.

    soagen generate examples/two_arms_box_mpc.yaml --mpc-step 0.05 \
        --out out/mpc/two_arms_box_mpc
    python3 examples/mpc_rti_two_arms_box.py [out/mpc/two_arms_box_mpc] [--duration 4]

A closed chain: two 6R arms hold a 2 kg box with bent elbows (12 joints, 6 closure rows,
6 DOF: the box's pose). The controller predicts with the exported RK4 step of 0.05 s of
``ode_ind`` (x_ind = [q (12); the six independent joint rates]) over N = 10 stages (0.5
s ahead) and commands all twelve joint torques (|tau| <= 40 N m; the arms' squeeze on the
box, which the motion does not fix, is set by the small torque weight). Task: from rest at
q = 0 (box at [0, 0, 0.4] m, level) lift the box 5 cm in the first second, then carry it
5 cm sideways (world y) in the next, each a smooth (1 - cos) ramp, keeping it level. The
least-squares residual (box position and tilt errors, joint rates, torques) is nonlinear
in q; its Gauss-Newton Jacobian comes from the folder's ``kinematics`` function (CasADi's
virtual machine). The plant is the full ``ode`` (all 24 joint states) by RK4 at 2 ms.
Uses nothing of soagen.

Why 20 Hz and 0.5 s: each ramp lasts 1 s (its spectrum below about 2 Hz), so 20 samples
per ramp and a horizon of half a ramp; one RTI iteration (40 calls of the 18-state,
12-input stage Jacobian, a QP of 10 stages with 12 inputs) took 8 ms of CPU median, 15 ms
max here (26.7 / 48.0 ms of wall clock on a loaded machine, docs/mpc.md), which fits
50 ms and would not fit 20 ms (50 Hz).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mpc_rti_core import RTI, ModelFolder, Residual, rk4_plant, summary

CONTROL_DT = 0.05  # s: 20 Hz
HORIZON = 10  # stages of the exported step (0.05 s): 0.5 s ahead
PLANT_SUBSTEPS = 25  # RK4 steps of 2 ms per control interval
TORQUE_MAX = 40.0  # N m per joint
LIFT, SHIFT, RAMP = 0.05, 0.05, 1.0  # m, m, s: lift during [0, 1] s, shift during [1, 2] s
START_ITERATIONS = 10  # SQP iterations at x0 before the loop starts; one per sample after


def _ramp(s: np.ndarray) -> np.ndarray:
    """0 -> 1 smoothly (1 - cos) for s in [0, 1], 0 before, 1 after."""
    s = np.clip(s, 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * s))


def reference(t: np.ndarray | float) -> np.ndarray:
    """Box centre offset from its start (m, world frame) at times ``t`` (s): rows."""
    t = np.atleast_1d(np.asarray(t, float))
    shift, lift = SHIFT * _ramp((t - RAMP) / RAMP), LIFT * _ramp(t / RAMP)
    return np.stack([0.0 * t, shift, lift], axis=1)


def residual(model: ModelFolder, p: list[float], centre: np.ndarray) -> Residual:
    """Residual [box position error; box tilt (3); joint rates; torques] and weights."""
    nq, nv, nu = model.nq, len(model.ind), len(model.info["names"]["tau"])
    kinematics = model.load("kinematics").expand()
    x, u, ref = ca.SX.sym("x", nq + nv), ca.SX.sym("u", nu), ca.SX.sym("ref", 3)
    out = kinematics.call({"q": x[:nq], "qd": ca.SX.zeros(len(model.qd_names)), "p": p})
    R = out["R_loads"]  # the box's rotation; the reference keeps it level (identity)
    tilt = 0.5 * ca.vertcat(R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1])
    r = ca.vertcat(out["p_loads"] - centre - ref, tilt, x[nq:], u)
    f = ca.Function("r", [x, u, ref], [r, ca.jacobian(r, ca.vertcat(x, u))])
    stage = np.array([1e5] * 3 + [1e4] * 3 + [1.0] * nv + [1e-3] * nu)
    weights = np.tile(stage, (HORIZON + 1, 1))
    weights[-1, :-nu] *= 5.0
    weights[-1, -nu:] = 0.0  # no input at the terminal stage
    return Residual(f, weights, np.zeros((HORIZON + 1, 3)))


def run(
    folder: Path,
    duration: float,
    horizon: int = HORIZON,
    progress: bool = False,
    compiled: bool = True,
) -> tuple[dict[str, np.ndarray], RTI, ModelFolder]:
    """Closed loop for ``duration`` s: times, box centre offset and tilt, references."""
    model = ModelFolder(folder, compiled=compiled)
    p = [par["default"] for par in model.info["parameters"]]
    kin = model.load("kinematics")
    x = np.zeros(model.nq + len(model.qd_names))  # q = 0: the box level at 0.4 m
    centre = np.asarray(kin(x[: model.nq], x[model.nq :], p)[5]).ravel()
    res = residual(model, p, centre)
    if horizon != HORIZON:
        res.weights = np.vstack([res.weights[:horizon], res.weights[-1:]])
        res.reference = res.reference[: horizon + 1]
    nu = len(model.info["names"]["tau"])
    bound = [TORQUE_MAX] * nu
    rti = RTI(model.step_jac, p, horizon, res, [-b for b in bound], bound, model.h, CONTROL_DT)
    plant = rk4_plant(model.ode(), p, CONTROL_DT, PLANT_SUBSTEPS)
    closure = model.load("closure")
    res.reference[:] = reference(model.h * np.arange(horizon + 1))
    cold_start_s = rti.initialise(model.reduced(x), iterations=START_ITERATIONS)
    log: dict[str, list[object]] = {k: [] for k in ("t", "box", "tilt", "ref", "tau", "closure")}
    steps = round(duration / CONTROL_DT)
    for k in range(steps + 1):
        t = k * CONTROL_DT
        pose = kin(x[: model.nq], x[model.nq :], p)
        R = np.asarray(pose[6])
        log["t"].append(t)
        log["box"].append(np.asarray(pose[5]).ravel() - centre)
        log["tilt"].append(float(np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0))))
        log["ref"].append(reference(t)[0])
        log["closure"].append(float(np.max(np.abs(np.asarray(closure(x[: model.nq], p)[0])))))
        if k == steps:
            break
        res.reference[:] = reference(t + model.h * np.arange(horizon + 1))
        u = rti.step(model.reduced(x))
        log["tau"].append(u)
        x = plant(x, u).full().ravel()
        if progress and (k + 1) % 20 == 0:
            e = np.linalg.norm(np.asarray(log["box"][-1]) - log["ref"][-1])
            print(f"  t = {t:.1f} s: box position error {e * 1e3:.2f} mm, tilt "
                  f"{log['tilt'][-1]:.1e} rad", flush=True)  # fmt: skip
    out = {k: np.array(v) for k, v in log.items()}
    out["solve_s"] = np.array(rti.stats.solve_s)
    out["cold_start_s"] = np.array(cold_start_s)
    return out, rti, model


def tracking_errors(log: dict[str, np.ndarray], after: float = 0.0) -> tuple[float, float, float]:
    """Largest box position error (m) and tilt (rad) from ``after`` s on; the final error.

    NaN propagates (numpy's max keeps it).
    """
    keep = log["t"] >= after
    e = np.linalg.norm(log["box"] - log["ref"], axis=1)
    return float(np.max(e[keep])), float(np.max(log["tilt"][keep])), float(e[-1])


def plot(log: dict[str, np.ndarray], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    for i, label in ((1, "y"), (2, "z")):
        axes[0].plot(log["t"], log["box"][:, i] * 1e3, label=f"box {label} (mm)")
        axes[0].plot(log["t"], log["ref"][:, i] * 1e3, ":", label="reference")
    axes[1].plot(log["t"][:-1], log["tau"], lw=0.8)
    axes[1].set_ylabel("joint torque (N m)")
    axes[2].plot(log["t"][:-1], log["solve_s"] * 1e3, ".", ms=3, label="RTI time (ms)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper left", fontsize=8)
    axes[2].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", default="out/mpc/two_arms_box_mpc")
    parser.add_argument("--duration", type=float, default=4.0, help="closed-loop time (s)")
    parser.add_argument("--horizon", type=int, default=HORIZON, help="stages")
    parser.add_argument("--plot", default="mpc_rti_two_arms_box.png")
    parser.add_argument("--vm", action="store_true", help="CasADi's virtual machine, no gcc")
    args = parser.parse_args()
    log, rti, model = run(Path(args.folder), args.duration, args.horizon, True, not args.vm)
    if model.compile_s:
        print(f"compiled lib{model.name}.so in {model.compile_s:.1f} s")
    worst, tilt, final = tracking_errors(log)
    print(f"largest box position error {worst * 1e3:.2f} mm, tilt {tilt:.1e} rad; final "
          f"error {final * 1e3:.3f} mm; closure residual at the end "
          f"{log['closure'][-1]:.1e}")  # fmt: skip
    print(summary(rti.stats))
    print(f"cold start before the loop: {START_ITERATIONS} SQP iterations in "
          f"{float(log['cold_start_s']) * 1e3:.1f} ms")  # fmt: skip
    plot(log, Path(args.plot))
    print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
