"""SQP real-time iteration (RTI) on a model folder's compiled MPC stage functions.

Shared by ``mpc_rti_two_wheeled_cart.py`` and ``mpc_rti_two_arms_box.py``; uses nothing of
soagen, only a folder written by ``soagen generate TOPOLOGY --mpc-step H`` (model.json,
the ``.casadi`` files and the C source). Its C is compiled once into ``lib<model>.so``
beside the source (gcc ``-O1 -march=native``), and the stage function ``<model>_step_jac(x, u, p) ->
(x_next, A, B)`` (one RK4 step of h and its exact Jacobians) is called from that library
through ``casadi.external``.

The controller solves, once per sample, the QP of one Gauss-Newton SQP iteration of the
multiple-shooting problem

    min  sum_k |W_k^1/2 r(x_k, u_k, k)|^2      (k = 0..N; r a least-squares residual)
    s.t. x_0 = x_measured,  x_k+1 = F(x_k, u_k),  u_min <= u_k <= u_max

linearised at the previous solution shifted by one interval (warm start):
F(x, u) ~ F(xb, ub) + A (x - xb) + B (u - ub), r ~ r(xb) + J (w - wb), Hessian J^T W J.
The QP is solved by HPIPM (``casadi.conic``) in its OCP form: variables ordered
[x_0 u_0 x_1 u_1 ... x_N], equality rows [A_k B_k -I] per stage, so its Riccati-based
interior-point method runs in O(N (n + m)^3) and handles the input bounds itself.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

COMPILE_FLAGS = ("-O1", "-march=native", "-fPIC", "-shared")
"""gcc flags of the library (built where it runs): -O2 took 40-60 % longer on the cart's
stage functions and ran them no faster; -march=native gains about 5 %."""
PROXIMAL = 1e-6
"""Weight of |w - w_iterate|^2 added to the Gauss-Newton Hessian (no bias at convergence)."""


class ModelFolder:
    """A model folder with MPC stage functions: names, sizes, the compiled step_jac."""

    def __init__(
        self, folder: Path, compile_flags: tuple[str, ...] = COMPILE_FLAGS, compiled: bool = True
    ) -> None:
        """Read ``folder``; compile its C into a library unless ``compiled`` is False.

        Without the library ``step_jac`` runs from its ``.casadi`` file in CasADi's
        virtual machine (slow; for tests that should not wait for gcc).
        """
        self.folder = Path(folder)
        self.info = json.loads((self.folder / "model.json").read_text(encoding="utf-8"))
        self.name = self.info["name"]
        if "mpc" not in self.info:
            raise SystemExit(
                f"{folder}: no MPC stage functions (generate it with soagen generate "
                "TOPOLOGY --out DIR --mpc-step 0.05)"
            )
        self.h = float(self.info["mpc"]["step"])
        """The step of the stage functions (s)."""
        self.q_names = self.info["names"]["q"]
        self.qd_names = [n.removesuffix("_d") for n in self.info["names"]["qd"]]
        partition = self.info["partition"]
        self.ind = (
            [self.qd_names.index(n) for n in partition["independent"]]
            if partition
            else list(range(len(self.qd_names)))
        )
        self.nq = len(self.q_names)
        self.compile_s = 0.0
        """Seconds gcc took for the library (0 if it was already there)."""
        self.library: Path | None
        if compiled:
            self.library = self._compile(compile_flags)
            self.step_jac = ca.external(self.c_name("step_jac"), str(self.library))
        else:
            self.library = None
            self.step_jac = self.load("step_jac")

    def ode(self) -> ca.Function:
        """The full ``ode`` (x = [q; qd]): from the library if compiled, else its file."""
        if self.library is None:
            return self.load("ode")
        return ca.external(self.c_name("ode"), str(self.library))

    def c_name(self, function: str) -> str:
        return str(self.info["functions"][function]["c_name"])

    def load(self, function: str) -> ca.Function:
        """A function of the folder from its ``.casadi`` file (CasADi's virtual machine)."""
        return ca.Function.load(str(self.folder / self.info["functions"][function]["file"]))

    def _compile(self, flags: tuple[str, ...]) -> Path:
        source = self.folder / f"{self.name}.c"
        library = self.folder / f"lib{self.name}.so"
        if library.exists() and library.stat().st_mtime >= source.stat().st_mtime:
            return library
        partial = library.with_suffix(f".so.{os.getpid()}")
        start = time.perf_counter()
        subprocess.run(["gcc", *flags, str(source), "-o", str(partial), "-lm"], check=True)
        self.compile_s = time.perf_counter() - start
        os.replace(partial, library)
        return library

    def reduced(self, x: np.ndarray) -> np.ndarray:
        """The stage state [q; qd_ind] of a full state [q; qd] (trees: x itself)."""
        return np.concatenate([x[: self.nq], x[self.nq :][self.ind]])


def rk4_plant(ode: ca.Function, p: list[float], dt: float, substeps: int) -> ca.Function:
    """``plant(x, u) -> x``: ``substeps`` RK4 steps of ``dt / substeps`` of the full ``ode``."""
    x = ca.MX.sym("x", ode.size1_in(0))
    u = ca.MX.sym("u", ode.size1_in(1))
    h, xk = dt / substeps, x
    for _ in range(substeps):
        k1 = ode(xk, u, p)
        k2 = ode(xk + h / 2 * k1, u, p)
        k3 = ode(xk + h / 2 * k2, u, p)
        k4 = ode(xk + h * k3, u, p)
        xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    plant = ca.Function("plant", [x, u], [xk])
    return plant if ode.is_a("External") else plant.expand()


@dataclass
class Residual:
    """The least-squares residual r(x, u, k) of every stage and its weights.

    ``function(x, u, yref) -> (r, J)`` with J = dr/d[x; u] (ny x (nx + nu)); ``weights``
    (N + 1, ny) per stage (the last row the terminal stage, where u does not enter);
    ``reference`` (N + 1, ny_ref) the yref of each stage, updated by the caller per sample.
    ``linear``: J is constant, so the Hessian is formed once.
    """

    function: ca.Function
    weights: np.ndarray
    reference: np.ndarray
    linear: bool = False


@dataclass
class Stats:
    """Per-sample figures of a run."""

    solve_s: list[float] = field(default_factory=list)
    """Wall-clock time of each sample's RTI step (s)."""
    cpu_s: list[float] = field(default_factory=list)
    """CPU time of this thread in each step (s): the wall time less preemption by other
    processes on a shared machine."""
    qp_iterations: list[int] = field(default_factory=list)
    qp_failures: int = 0
    """QPs HPIPM did not solve to its tolerances (their solution is used all the same)."""
    bound_violation: list[float] = field(default_factory=list)
    """max(0, |u| - bound) over the horizon's inputs of each QP solution (N m)."""


class RTI:
    """SQP real-time iteration over N stages of the compiled ``step_jac`` (module doc)."""

    def __init__(
        self,
        step_jac: ca.Function,
        p: list[float],
        horizon: int,
        residual: Residual,
        u_min: np.ndarray,
        u_max: np.ndarray,
        h: float,
        sample_time: float,
        hpipm_options: dict[str, object] | None = None,
        proximal: float = PROXIMAL,
    ) -> None:
        """``h``: the stages' step (s); ``sample_time``: the controller's period (s)."""
        self.N, self.p = horizon, list(p)
        self.h, self.sample_time = h, sample_time
        self.proximal = proximal
        """Weight of the proximal term eps |w - w_iterate|^2 (see :meth:`_cost`)."""
        self.nx, self.nu = step_jac.size1_in(0), step_jac.size1_in(1)
        nx, nu, N = self.nx, self.nu, self.N
        self.residual = residual
        self.residuals = residual.function.map(N + 1, "serial")
        self.u_min, self.u_max = np.asarray(u_min, float), np.asarray(u_max, float)
        self.n = (N + 1) * nx + N * nu
        # variable offsets: x_k at k (nx + nu), u_k after it
        self.ix = np.array([k * (nx + nu) + np.arange(nx) for k in range(N + 1)])
        self.iu = np.array([k * (nx + nu) + nx + np.arange(nu) for k in range(N)])
        rows, cols = [], []
        for k in range(N):  # stage k: rows [A_k B_k -I], column by column
            r = k * nx + np.arange(nx)
            for c in np.concatenate([self.ix[k], self.iu[k]]):
                rows += list(r)
                cols += [c] * nx
            rows += list(r)
            cols += list(self.ix[k + 1])
        ids = ca.DM.triplet(rows, cols, ca.DM(np.arange(len(rows)) + 1.0), N * nx, self.n)
        self.a_sparsity = ids.sparsity()
        nz = np.empty(len(rows), dtype=int)  # triplet j is nonzero nz[j] of the matrix
        nz[np.asarray(ids.nonzeros(), dtype=int) - 1] = np.arange(len(rows))
        self.prepare = self._preparation(step_jac, nz)
        blocks = [ca.Sparsity.dense(nx + nu, nx + nu)] * N + [ca.Sparsity.dense(nx, nx)]
        self.h_sparsity = ca.diagcat(*[ca.DM(b, 1.0) for b in blocks]).sparsity()
        options: dict[str, object] = {
            "N": N,
            "nx": [nx] * (N + 1),
            "nu": [nu] * N + [0],
            "ng": [0] * (N + 1),
            "print_problem": False,
            "print_time": False,
            "error_on_fail": False,
            # CasADi passes every variable to HPIPM as boxed, an infinite bound as +-inf;
            # at the default 1e8 the complementarity test never passes (100 iterations),
            # at 1e4 (beyond any state here) it converges in about 10
            "inf": 1e4,
            # warm_start: HPIPM starts from the shifted guess (x0), 4 iterations instead of 7
            "hpipm": {"mode": "speed", "iter_max": 50, "warm_start": 1, "res_g_max": 1e-6,
                      "res_b_max": 1e-8, "res_d_max": 1e-8, "res_m_max": 1e-8,
                      **(hpipm_options or {})},
        }  # fmt: skip
        self.qp = ca.conic("qp", "hpipm", {"a": self.a_sparsity, "h": self.h_sparsity}, options)
        self.lbx = np.full(self.n, -np.inf)
        self.ubx = np.full(self.n, np.inf)
        self.lbx[self.iu.ravel()] = np.tile(self.u_min, N)
        self.ubx[self.iu.ravel()] = np.tile(self.u_max, N)
        self.X = np.zeros((N + 1, nx))
        self.U = np.zeros((N, nu))
        self._hessian: ca.DM | None = None
        self._g0 = np.zeros((horizon + 1, self.nx + self.nu))
        self._reference_key = b""
        self.stats = Stats()

    def _preparation(self, step_jac: ca.Function, nz: np.ndarray) -> ca.Function:
        """``prepare(Xb, Ub) -> (a_nz, b)``: the QP's equality rows at the iterate.

        One call of the compiled stage function per stage (``map``), then the nonzeros
        of the rows [A_k B_k -I] in the constraint matrix's order and the right-hand
        sides A_k xb_k + B_k ub_k - F(xb_k, ub_k), all in one CasADi call.
        """
        N, nx, nu = self.N, self.nx, self.nu
        Xb, Ub = ca.MX.sym("Xb", nx, N), ca.MX.sym("Ub", nu, N)
        F, A, B = step_jac.map(N, "serial")(Xb, Ub, self.p)
        values, rhs = [], []
        for k in range(N):
            AB = ca.horzcat(A[:, k * nx : (k + 1) * nx], B[:, k * nu : (k + 1) * nu])
            values += [ca.vec(AB), -ca.DM.ones(nx)]
            rhs.append(ca.mtimes(AB, ca.vertcat(Xb[:, k], Ub[:, k])) - F[:, k])
        order = np.argsort(nz)  # nonzero j of the matrix is triplet order[j]
        a_nz = ca.vertcat(*values)[order.tolist()]
        return ca.Function("prepare", [Xb, Ub], [a_nz, ca.vertcat(*rhs)])

    def _shift(self) -> None:
        """Warm start of the next sample: the solution moved on by the sample time.

        Nodes are interpolated linearly at t_k + sample time (the last held), inputs
        taken piecewise constant from the interval that time falls in.
        """
        s = self.sample_time / self.h
        k = np.arange(self.N + 1) + s
        lo = np.minimum(np.floor(k).astype(int), self.N)
        hi = np.minimum(lo + 1, self.N)
        frac = (k - np.floor(k))[:, None]
        self.X = (1 - frac) * self.X[lo] + frac * self.X[hi]
        self.U = self.U[np.minimum(np.floor(k[:-1]).astype(int), self.N - 1)]

    def initialise(self, x0: np.ndarray, u: np.ndarray | None = None, iterations: int = 0) -> float:
        """Every node at ``x0``, every input ``u`` (default 0), then the cold start.

        ``iterations`` full SQP iterations at x0 before the loop starts: the plant waits
        at x0, as a real controller is initialised before it is switched on. Returns
        their time (s).
        """
        self.X[:] = x0
        self.U[:] = 0.0 if u is None else u
        start = time.perf_counter()
        for _ in range(iterations):
            self._iterate(x0)
        self.stats.qp_iterations.clear()
        self.stats.qp_failures = 0
        return time.perf_counter() - start

    def _cost(self) -> tuple[ca.DM, np.ndarray]:
        """The Gauss-Newton Hessian J^T W J + eps I and gradient J^T W (r - J wb) - eps wb.

        (The proximal eps |w - wb|^2: HPIPM's square-root Riccati factorises the
        cost-to-go, which unweighted states, such as the cart's contact points, leave
        singular.) For a linear residual r(w) = r(0) + J w the gradient is J^T W r(0) -
        eps wb, so the residual is evaluated only when its reference changes.
        """
        N, nx, nu = self.N, self.nx, self.nu
        Uext = np.vstack([self.U, np.zeros((1, nu))])
        w_bar = np.hstack([self.X, Uext])
        linear = self.residual.linear
        key = self.residual.reference.tobytes()
        if not linear or self._hessian is None or key != self._reference_key:
            at = (0 * self.X, 0 * Uext) if linear else (self.X, Uext)
            r, J = self.residuals(at[0].T, at[1].T, self.residual.reference.T)
            r = np.asarray(r).T  # (N + 1, ny)
            J = np.asarray(J).reshape(r.shape[1], nx + nu, N + 1, order="F").transpose(2, 0, 1)
            W = self.residual.weights
            Hk = np.einsum("kri,krj->kij", J, W[:, :, None] * J) + self.proximal * np.eye(nx + nu)
            blocks = [Hk[k] for k in range(N)] + [Hk[N][:nx, :nx]]
            self._hessian = ca.DM(self.h_sparsity, np.concatenate(
                [b.ravel(order="F") for b in blocks]))  # fmt: skip
            self._g0 = np.einsum("kri,kr->ki", J, W * r)  # J^T W r at `at`
            if not linear:
                self._g0 -= np.einsum("kij,kj->ki", Hk - self.proximal * np.eye(nx + nu), w_bar)
            self._reference_key = key
        g = self._g0 - self.proximal * w_bar  # gradient in w, not in the step
        grad = np.zeros(self.n)
        grad[self.ix.ravel()] = g[:, :nx].ravel()
        grad[self.iu.ravel()] = g[:N, nx:].ravel()
        return self._hessian, grad

    def step(self, x0: np.ndarray, iterations: int = 1) -> np.ndarray:
        """One sample: ``iterations`` SQP iterations from the shifted guess; returns u_0."""
        start, cpu = time.perf_counter(), time.thread_time()
        for _ in range(iterations):
            self._iterate(x0)
        u0 = self.U[0].copy()
        over = np.maximum(self.U - self.u_max, self.u_min - self.U)
        self.stats.bound_violation.append(float(np.max(np.maximum(over, 0.0))))
        self._shift()
        self.stats.solve_s.append(time.perf_counter() - start)
        self.stats.cpu_s.append(time.thread_time() - cpu)
        return u0

    def _iterate(self, x0: np.ndarray) -> None:
        """One Gauss-Newton SQP iteration: linearise at the iterate, solve the QP, take it."""
        a_nz, rhs = self.prepare(self.X[:-1].T, self.U.T)
        H, g = self._cost()
        lbx, ubx = self.lbx.copy(), self.ubx.copy()
        lbx[self.ix[0]] = ubx[self.ix[0]] = x0
        w0 = np.zeros(self.n)
        w0[self.ix.ravel()] = self.X.ravel()
        w0[self.ix[0]] = x0
        # HPIPM's warm start must be strictly inside the bounds (on one it stops: MIN_STEP)
        inset = 1e-3 * (self.u_max - self.u_min)
        w0[self.iu.ravel()] = np.clip(self.U, self.u_min + inset, self.u_max - inset).ravel()
        sol = self.qp(h=H, g=ca.DM(g), a=ca.DM(self.a_sparsity, a_nz), lba=rhs, uba=rhs,
                      lbx=ca.DM(lbx), ubx=ca.DM(ubx), x0=ca.DM(w0))  # fmt: skip
        w = sol["x"].full().ravel()
        if np.all(np.isfinite(w)):  # else keep the iterate (counted as not converged)
            self.X = w[self.ix]
            self.U = w[self.iu]
        qp_stats = self.qp.stats()
        self.stats.qp_iterations.append(int(qp_stats.get("iter_count", -1)))
        self.stats.qp_failures += 0 if qp_stats.get("success", False) else 1


def summary(stats: Stats) -> str:
    """Median and largest time per sample, QP iterations, input bound check."""
    s, c = np.array(stats.solve_s) * 1e3, np.array(stats.cpu_s) * 1e3
    return (
        f"RTI per sample: median {np.median(s):.2f} ms, max {np.max(s):.2f} ms over {s.size} "
        f"samples (CPU time median {np.median(c):.2f} ms, max {np.max(c):.2f} ms); QP "
        f"iterations median {np.median(stats.qp_iterations):.0f}, max "
        f"{np.max(stats.qp_iterations)}, {stats.qp_failures} not converged; largest input "
        f"bound violation {np.max(stats.bound_violation):.1e}"
    )
