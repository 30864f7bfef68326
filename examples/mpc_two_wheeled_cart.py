"""Nonlinear MPC of the two-wheeled cart on the exported CasADi functions only.

    python3 examples/mpc_two_wheeled_cart.py [generated/two_wheeled_cart] [--duration 5]

Uses nothing of soagen: the model folder's ``model.json`` (names, partition) and its
``.casadi`` files. The controller (casadi Opti + IPOPT, exact Hessian) predicts with
``ode_ind`` (state x_ind = [q; qd_ind], the three independent velocities of model.json's
partition) over 1 s by multiple shooting with the trapezoidal rule; it balances the body
(h = 0.2 m, an inverted pendulum, starting 0.2 rad from upright) while driving the axle
midpoint to x = 1 m with heading 0.5 rad. The plant is the full ``ode`` (x = [q; qd],
all joints and both contact points) integrated by RK4 at 2 ms, the controller running at
50 Hz. Prints the final errors and the median solve time; saves the plot.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import casadi as ca
import numpy as np

H = 0.2  # m, the body's centre of mass above the axle
TARGET_X, TARGET_HEADING = 1.0, 0.5  # m, rad
CONTROL_DT = 0.02  # s: the controller runs at 50 Hz
PREDICTION_DT, HORIZON = 0.05, 20  # s, steps: 1 s ahead
PLANT_SUBSTEPS = 10  # RK4 steps of the plant per control interval
TAU_MAX = 4.0  # N m per wheel


class Cart:
    """The exported model: named access to its state entries and functions."""

    def __init__(self, folder: Path) -> None:
        info = json.loads((folder / "model.json").read_text(encoding="utf-8"))
        name = info["name"]
        self.ode = ca.Function.load(str(folder / f"{name}_ode.casadi"))
        self.ode_ind = ca.Function.load(str(folder / f"{name}_ode_ind.casadi"))
        self.q_names = info["names"]["q"]
        self.qd_names = [n.removesuffix("_d") for n in info["names"]["qd"]]
        self.ind = [self.qd_names.index(n) for n in info["partition"]["independent"]]
        self.nq = len(self.q_names)

    def q(self, x: object, name: str) -> object:
        return x[self.q_names.index(name)]

    def outputs(self, x: object) -> tuple[object, object, object]:
        """(axle-midpoint x (m), heading (rad), body pitch = spin - hub (rad)) of a state."""
        forward = (self.q(x, "left_contact_x") + self.q(x, "right_contact_x")) / 2
        pitch = self.q(x, "wheel_left_spin") - self.q(x, "hub_left")
        return forward, self.q(x, "wheel_left_heading"), pitch

    def reduced(self, x: np.ndarray) -> np.ndarray:
        """x_ind = [q; qd_ind] of a full state [q; qd]."""
        return np.concatenate([x[: self.nq], x[self.nq :][self.ind]])


def rk4(f: ca.Function, x: object, u: object, p: object, h: float) -> object:
    k1 = f(x, u, p)
    k2 = f(x + h / 2 * k1, u, p)
    k3 = f(x + h / 2 * k2, u, p)
    k4 = f(x + h * k3, u, p)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def controller(cart: Cart) -> tuple[ca.Opti, ca.MX, ca.MX, ca.MX]:
    """The MPC problem: decision variables X (x_ind per node), U (tau), parameter X0."""
    n = cart.ode_ind.size1_in(0)
    x, u = ca.MX.sym("x", n), ca.MX.sym("u", 2)
    f = ca.Function("f", [x, u], [cart.ode_ind(x, u, [H])]).expand()
    opti = ca.Opti()
    X, U, X0 = opti.variable(n, HORIZON + 1), opti.variable(2, HORIZON), opti.parameter(n)
    opti.subject_to(X[:, 0] == X0)
    Xdot = f.map(HORIZON + 1, "thread", 2)(X, ca.horzcat(U, U[:, -1]))
    # multiple shooting with the trapezoidal rule: one ode_ind per node, both ends of a step
    opti.subject_to(X[:, 1:] == X[:, :-1] + PREDICTION_DT / 2 * (Xdot[:, :-1] + Xdot[:, 1:]))
    opti.subject_to(opti.bounded(-TAU_MAX, ca.vec(U), TAU_MAX))
    cost = 0
    for k in range(1, HORIZON + 1):
        forward, heading, pitch = cart.outputs(X[:, k])
        weight = 10.0 if k == HORIZON else 1.0
        cost += weight * (20 * (forward - TARGET_X) ** 2 + 10 * (heading - TARGET_HEADING) ** 2
                          + 5 * pitch**2 + 0.05 * ca.sumsqr(X[cart.nq :, k]))  # fmt: skip
    cost += 1e-3 * ca.sumsqr(U)
    opti.minimize(cost)
    opti.solver("ipopt", {"print_time": False},
                {"print_level": 0, "max_iter": 100, "tol": 1e-6, "sb": "yes"})  # fmt: skip
    return opti, X, U, X0


def run(folder: Path, duration: float, progress: bool = False) -> dict[str, np.ndarray]:
    """Closed loop for ``duration`` s; returns the logged times, outputs and inputs."""
    cart = Cart(folder)
    opti, X, U, X0 = controller(cart)
    x_sym, u_sym = ca.MX.sym("x", cart.ode.size1_in(0)), ca.MX.sym("u", 2)
    xk = x_sym
    for _ in range(PLANT_SUBSTEPS):
        xk = rk4(cart.ode, xk, u_sym, [H], CONTROL_DT / PLANT_SUBSTEPS)
    plant = ca.Function("plant", [x_sym, u_sym], [xk]).expand()
    x = np.zeros(cart.ode.size1_in(0))
    x[cart.q_names.index("hub_left")] = x[cart.q_names.index("hub_right")] = -0.2  # pitch 0.2
    x[cart.q_names.index("left_contact_y")], x[cart.q_names.index("right_contact_y")] = 0.3, -0.3
    log: dict[str, list[float]] = {k: [] for k in ("t", "x", "heading", "pitch", "tau1",
                                                    "tau2", "solve_s")}  # fmt: skip
    steps = round(duration / CONTROL_DT)
    opti.set_initial(X, np.tile(cart.reduced(x)[:, None], (1, HORIZON + 1)))
    for k in range(steps + 1):
        forward, heading, pitch = (float(v) for v in cart.outputs(x))
        log["t"].append(k * CONTROL_DT)
        log["x"].append(forward)
        log["heading"].append(heading)
        log["pitch"].append(pitch)
        if k == steps:
            break
        opti.set_value(X0, cart.reduced(x))
        start = time.perf_counter()
        solution = opti.solve()
        log["solve_s"].append(time.perf_counter() - start)
        u = solution.value(U)[:, 0]
        opti.set_initial(X, np.hstack([solution.value(X)[:, 1:], solution.value(X)[:, -1:]]))
        opti.set_initial(U, np.hstack([solution.value(U)[:, 1:], solution.value(U)[:, -1:]]))
        log["tau1"].append(float(u[0]))
        log["tau2"].append(float(u[1]))
        x = plant(x, u).full().ravel()
        if progress and (k + 1) % 50 == 0:
            print(f"  t = {(k + 1) * CONTROL_DT:.1f} s: x {forward:+.3f} m, heading "
                  f"{heading:+.3f} rad, pitch {pitch:+.3f} rad", flush=True)  # fmt: skip
    return {k: np.array(v) for k, v in log.items()}


def plot(log: dict[str, np.ndarray], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    axes[0].plot(log["t"], log["x"], label="axle midpoint x (m)")
    axes[0].plot(log["t"], log["heading"], label="heading (rad)")
    axes[0].axhline(TARGET_X, ls=":", c="C0")
    axes[0].axhline(TARGET_HEADING, ls=":", c="C1")
    axes[1].plot(log["t"], log["pitch"], label="body pitch (rad)")
    axes[2].step(log["t"][:-1], log["tau1"], where="post", label="tau_1 (N m)")
    axes[2].step(log["t"][:-1], log["tau2"], where="post", label="tau_2 (N m)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", default="generated/two_wheeled_cart")
    parser.add_argument("--duration", type=float, default=5.0, help="closed-loop time (s)")
    parser.add_argument("--plot", default="mpc_two_wheeled_cart.png")
    args = parser.parse_args()
    log = run(Path(args.folder), args.duration, progress=True)
    print(f"after {log['t'][-1]:.2f} s: x error {abs(log['x'][-1] - TARGET_X) * 100:.3f} cm, "
          f"heading error {abs(log['heading'][-1] - TARGET_HEADING):.4f} rad, "
          f"pitch {log['pitch'][-1]:.4f} rad")  # fmt: skip
    print(
        f"median IPOPT solve {np.median(log['solve_s']) * 1e3:.1f} ms over "
        f"{len(log['solve_s'])} solves (max {log['solve_s'].max() * 1e3:.1f} ms)"
    )
    plot(log, Path(args.plot))
    print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
