"""Real-time MPC of two 6R arms carrying a box along a circle: SQP-RTI, closed chain, 50 Hz.

    soagen generate examples/two_arms_box.yaml --out out/mpc/two_arms_box --mpc-step 0.05
    python3 examples/mpc_rti_two_arms_box.py [out/mpc/two_arms_box] [--duration 4]

The two arms hold the 2 kg box rigidly (12 joints, 6 closure rows, 6 DOF); the controller
predicts with the exported RK4 step of 0.05 s of ``ode_ind`` (x_ind = [q (12); qd_ind
(6)], the independent rates of model.json's partition) over N = 10 stages (0.5 s ahead)
and commands all twelve joint torques (|tau| <= 30 N m). Task: from rest at q = 0 (box
centre at (0, 0, 0.4) m), move the box centre around a vertical circle of radius 5 cm in
the x-z plane at 0.5 Hz, holding its orientation; the first quarter second ramps the
circle in. The least-squares residual (box position and orientation error, independent
rates, torques) is nonlinear in q; its Gauss-Newton Jacobian comes from the folder's
``kinematics`` function (CasADi's virtual machine). The plant is the full ``ode`` (all 24
joint states) by RK4 at 2 ms. Uses nothing of soagen.

Why 50 Hz: the reference moves at 0.5 Hz and the arms' closed-loop motions are a few Hz,
so 50 Hz samples them ten times over; one RTI iteration (40 calls of the 18-state
Jacobian, a QP of 10 stages with 12 inputs) fits well inside its 20 ms.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mpc_rti_core import RTI, ModelFolder, Residual, rk4_plant, summary

CONTROL_DT = 0.02  # s: 50 Hz
HORIZON = 10  # stages of the exported step (0.05 s): 0.5 s ahead
PLANT_SUBSTEPS = 10  # RK4 steps of 2 ms per control interval
TAU_MAX = 30.0  # N m per joint
RADIUS, FREQUENCY = 0.05, 0.5  # m, Hz: the circle
RAMP = 0.25  # s over which the circle's radius grows from 0
START_ITERATIONS = 10  # SQP iterations at x0 before the loop starts; one per sample after


def reference(t: np.ndarray | float, centre: np.ndarray) -> np.ndarray:
    """Box-centre position (m) at times ``t`` (s): rows of (x, y, z)."""
    t = np.atleast_1d(np.asarray(t, float))
    r = RADIUS * np.clip(t / RAMP, 0.0, 1.0)
    w = 2 * np.pi * FREQUENCY
    return centre + np.stack([r * np.sin(w * t), 0 * t, r * (1 - np.cos(w * t))], axis=1)


def residual(model: ModelFolder, p: list[float], R0: np.ndarray) -> Residual:
    """Residual [box position - ref (3); orientation error (3); qd_ind; tau] with weights."""
    nq, nv, nu = model.nq, len(model.ind), len(model.info["names"]["tau"])
    kinematics = model.load("kinematics").expand()
    x, u, ref = ca.SX.sym("x", nq + nv), ca.SX.sym("u", nu), ca.SX.sym("ref", 3)
    out = kinematics.call({"q": x[:nq], "qd": ca.SX.zeros(len(model.qd_names)), "p": p})
    E = ca.mtimes(R0.T, out["R_loads"])  # the box's rotation from its start, body axes
    angle = 0.5 * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])
    r = ca.vertcat(out["p_loads"] - ref, angle, x[nq:], u)
    f = ca.Function("r", [x, u, ref], [r, ca.jacobian(r, ca.vertcat(x, u))])
    stage = np.array([1e4] * 3 + [1e3] * 3 + [1.0] * nv + [1e-4] * nu)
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
    """Closed loop for ``duration`` s; the log of times, box positions, references, inputs."""
    model = ModelFolder(folder, compiled=compiled)
    p = [par["default"] for par in model.info["parameters"]]
    kin = model.load("kinematics")
    nx_full = model.nq + len(model.qd_names)
    x = np.zeros(nx_full)  # q = 0 closes the loop: the box centre at (0, 0, 0.4)
    pose = kin(x[: model.nq], x[model.nq :], p)
    centre, R0 = np.asarray(pose[5]).ravel(), np.asarray(pose[6])
    res = residual(model, p, R0)
    if horizon != HORIZON:
        res.weights = np.vstack([res.weights[:horizon], res.weights[-1:]])
        res.reference = res.reference[: horizon + 1]
    nu = len(model.info["names"]["tau"])
    rti = RTI(model.step_jac, p, horizon, res, [-TAU_MAX] * nu, [TAU_MAX] * nu, model.h, CONTROL_DT)
    plant = rk4_plant(model.ode(), p, CONTROL_DT, PLANT_SUBSTEPS)
    cold_start_s = rti.initialise(model.reduced(x), iterations=START_ITERATIONS)
    log: dict[str, list[object]] = {k: [] for k in ("t", "box", "ref", "tau", "closure")}
    closure = model.load("closure")
    steps = round(duration / CONTROL_DT)
    for k in range(steps + 1):
        t = k * CONTROL_DT
        box = np.asarray(kin(x[: model.nq], x[model.nq :], p)[5]).ravel()
        log["t"].append(t)
        log["box"].append(box)
        log["ref"].append(reference(t, centre)[0])
        log["closure"].append(float(np.max(np.abs(closure(x[: model.nq], p)[0]))))
        if k == steps:
            break
        res.reference[:] = reference(t + model.h * np.arange(horizon + 1), centre)
        u = rti.step(model.reduced(x))
        log["tau"].append(u)
        x = plant(x, u).full().ravel()
        if progress and (k + 1) % 50 == 0:
            error = np.linalg.norm(box - log["ref"][-1]) * 1e3
            print(f"  t = {t + CONTROL_DT:.1f} s: box tracking error {error:.2f} mm", flush=True)
    out = {k: np.array(v) for k, v in log.items()}
    out["solve_s"] = np.array(rti.stats.solve_s)
    out["cold_start_s"] = np.array(cold_start_s)
    return out, rti, model


def tracking_errors(log: dict[str, np.ndarray], after: float = 1.0) -> tuple[float, float]:
    """RMS and largest box-centre error (m) after ``after`` s (NaN propagates)."""
    keep = log["t"] >= after
    e = np.linalg.norm(log["box"][keep] - log["ref"][keep], axis=1)
    return float(np.sqrt(np.mean(e**2))), float(np.max(e))


def plot(log: dict[str, np.ndarray], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    for i, c in enumerate("xz"):
        j = (0, 2)[i]
        axes[0].plot(log["t"], log["box"][:, j] * 1e3, c=f"C{i}", label=f"box {c} (mm)")
        axes[0].plot(log["t"], log["ref"][:, j] * 1e3, ":", c=f"C{i}", label=f"reference {c}")
    axes[1].plot(log["t"][:-1], log["tau"], lw=0.8)
    axes[1].set_ylabel("tau (N m)")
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
    parser.add_argument("folder", nargs="?", default="out/mpc/two_arms_box")
    parser.add_argument("--duration", type=float, default=4.0, help="closed-loop time (s)")
    parser.add_argument("--horizon", type=int, default=HORIZON, help="stages")
    parser.add_argument("--plot", default="mpc_rti_two_arms_box.png")
    args = parser.parse_args()
    log, rti, model = run(Path(args.folder), args.duration, args.horizon, progress=True)
    if model.compile_s:
        print(f"compiled lib{model.name}.so in {model.compile_s:.1f} s")
    rms, worst = tracking_errors(log)
    print(f"box-centre tracking error after 1 s: RMS {rms * 1e3:.3f} mm, max {worst * 1e3:.3f} "
          f"mm; closure residual at the end {log['closure'][-1]:.1e} m")  # fmt: skip
    print(summary(rti.stats))
    print(f"cold start before the loop: {START_ITERATIONS} SQP iterations in "
          f"{float(log['cold_start_s']) * 1e3:.1f} ms")  # fmt: skip
    plot(log, Path(args.plot))
    print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
