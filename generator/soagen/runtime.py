"""Stage 7: use a generated model folder: load its functions, compile and load its C.

Nothing here imports the symbolic stages: a model folder written by ``soagen generate``
is used through casadi and the C compiler alone.
"""

from __future__ import annotations

import json
import subprocess
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

C_FLAGS: tuple[str, ...] = (
    "-std=c99",
    "-O2",
    "-Wall",
    "-Wextra",
    "-pedantic",
    "-Werror",
    "-Wno-unused-parameter",
)
"""Warnings as errors; CasADi's own harness also silences unused parameters."""


@dataclass(frozen=True)
class GeneratedModel:
    """A model folder: its description (model.json) and its functions by short name."""

    folder: Path
    info: dict[str, Any]
    functions: dict[str, ca.Function]

    @property
    def parameter_defaults(self) -> list[float]:
        """Default p, in the order of the ``p`` input."""
        return [par["default"] for par in self.info["parameters"]]


def load_model(folder: str | Path) -> GeneratedModel:
    """Load model.json and every ``<model>_<function>.casadi`` of a model folder."""
    folder = Path(folder)
    info = json.loads((folder / "model.json").read_text(encoding="utf-8"))
    functions = {
        name: ca.Function.load(str(folder / spec["file"]))
        for name, spec in info["functions"].items()
    }
    return GeneratedModel(folder, info, functions)


def compile_shared_library(
    folder: str | Path,
    out: str | Path | None = None,
    flags: tuple[str, ...] = C_FLAGS,
    extra_sources: tuple[Path, ...] = (),
) -> Path:
    """Compile a model folder's ``<model>.c`` and ``extra_sources`` into a shared library."""
    folder = Path(folder)
    info = json.loads((folder / "model.json").read_text(encoding="utf-8"))
    sources = [str(folder / f"{info['name']}.c"), *map(str, extra_sources)]
    lib = Path(out) if out else folder / f"lib{info['name']}.so"
    subprocess.run(
        ["gcc", *flags, "-fPIC", "-shared", *sources, "-o", str(lib), "-lm"],
        check=True,
        capture_output=True,
        text=True,
    )
    return lib


def load_compiled(folder: str | Path, lib: str | Path) -> dict[str, ca.Function]:
    """The compiled C functions of a model folder, callable like the CasADi ones."""
    info = json.loads((Path(folder) / "model.json").read_text(encoding="utf-8"))
    return {name: ca.external(spec["c_name"], str(lib)) for name, spec in info["functions"].items()}


def rk4_step(
    ode: ca.Function, x: np.ndarray, u: np.ndarray, p: list[float], h: float
) -> np.ndarray:
    """One classical Runge-Kutta step of x' = ode(x, u, p) with step h (s)."""

    def f(y: np.ndarray) -> np.ndarray:
        return ode(y, u, p).full().ravel()

    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


# Dormand-Prince 5(4) tableau (Hairer, Norsett, Wanner, Solving ODEs I, table 5.2).
_DP_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0)
_DP_A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
    (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84),
)
_DP_E = (71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40)


@dataclass
class Trajectory:
    """Accepted states of a simulation: times t (s) and states x = [q; qd] (rows)."""

    t: np.ndarray
    x: np.ndarray
    largest_correction: float
    """Largest Newton correction of q in one projection (rad, m): the drift per step."""


def _dopri_step(f, t: float, x: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    k: list[np.ndarray] = []
    for c, a in zip(_DP_C, _DP_A, strict=True):
        k.append(
            f(
                t + c * h,
                x + h * sum((ai * ki for ai, ki in zip(a, k, strict=False)), np.zeros_like(x)),
            )
        )
    x_new = x + h * sum(ai * ki for ai, ki in zip(_DP_A[6], k, strict=False))
    err = h * sum(ei * ki for ei, ki in zip(_DP_E, k, strict=True))
    return x_new, err


RANK_RCOND = 1e-10
"""Singular values below this (relative) count as zero in the projections' least squares.

A redundant closure (self-stress) has an exactly singular G whose zero singular value
comes out at ~1e-15 in floating point: numpy's default cut (eps * size) can keep it and
divide roundoff by it (seen on the two-wheeled cart: a 0.46 rad/s jump in one step).
"""


def gauss_newton(
    residual_and_jacobian: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    q0: np.ndarray,
    tol: float,
    iters: int,
) -> tuple[np.ndarray, float, float]:
    """Q near q0 with r(q) = 0 by minimum-norm Gauss-Newton steps.

    Returns (q, sum of the largest step entries, final max |r|); stops at max |r| <= tol.
    """
    q, moved = np.array(q0, dtype=float), 0.0
    for _ in range(iters):
        r, dr = residual_and_jacobian(q)
        if not r.size or np.abs(r).max() <= tol:
            return q, moved, float(np.abs(r).max(initial=0.0))
        step = np.linalg.lstsq(dr, r.ravel(), rcond=RANK_RCOND)[0]
        q -= step
        moved += float(np.abs(step).max())
    return q, moved, float(np.abs(residual_and_jacobian(q)[0]).max(initial=0.0))


class ClosureProjection:
    """Holds a closed chain on its constraint manifold between integration steps.

    q: Gauss-Newton on the generated closure residual (minimum-norm steps over all
    joints); qd: orthogonal projection onto the null space of the generated G. Uses no
    partition of q, so it cannot meet a singular E_dep.
    """

    def __init__(self, closure: ca.Function, p: list[float]) -> None:
        self.n_q = closure.size1_in(0)  # joints and rolling contacts: x = [q; qd]
        q = ca.MX.sym("q", self.n_q)
        r, G = closure(q, p)
        self.residual_and_jacobian = ca.Function("rj", [q], [r, ca.jacobian(r, q)])
        self.G = ca.Function("G", [q], [G])

    def _rj(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, dr = self.residual_and_jacobian(q)
        return r.full().ravel(), dr.full()

    def __call__(self, x: np.ndarray, tol: float = 1e-12) -> tuple[np.ndarray, float]:
        n = self.n_q
        q, moved, _ = gauss_newton(self._rj, x[:n], tol, 20)
        G, qd = self.G(q).full(), x[n:].copy()
        qd -= np.linalg.lstsq(G, G @ qd, rcond=RANK_RCOND)[0]
        return np.concatenate([q, qd]), moved


def simulate(
    model: GeneratedModel,
    x0: np.ndarray,
    t_end: float,
    u=None,  # type: ignore[no-untyped-def]
    p: list[float] | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-9,
    h_max: float = 0.01,
    stop=None,  # type: ignore[no-untyped-def]
) -> Trajectory:
    """Integrate the model's ``ode`` from x0 = [q; qd] to t_end (s), adaptive DOPRI5(4).

    ``u(t, x)`` gives the inputs tau at time t and state x (default zero): open-loop
    histories or state feedback. Closed chains are projected back onto the closure after
    every accepted step (:class:`ClosureProjection`). ``stop(t, x)`` true after an
    accepted step ends the run there (e.g. a vehicle that has rolled over).
    """
    p = model.parameter_defaults if p is None else p
    n_u = model.info["sizes"]["tau"]
    u = u or (lambda _t, _x: np.zeros(n_u))
    ode = model.functions["ode"]
    project = (
        ClosureProjection(model.functions["closure"], p) if "closure" in model.functions else None
    )

    def f(t: float, x: np.ndarray) -> np.ndarray:
        return ode(x, u(t, x), p).full().ravel()

    t, x, h = 0.0, np.asarray(x0, float), min(h_max, 1e-3)
    if project is not None:  # start on the constraint manifold; traj.x[0] is that state
        x, _ = project(x)
    ts, xs, largest = [t], [x.copy()], 0.0
    while t < t_end - 1e-15:
        h = min(h, t_end - t)
        x_new, err = _dopri_step(f, t, x, h)
        scale = atol + rtol * np.maximum(np.abs(x), np.abs(x_new))
        e = float(np.sqrt(np.mean((err / scale) ** 2)))
        if e <= 1.0:
            t, x = t + h, x_new
            if project is not None:
                x, moved = project(x)
                largest = max(largest, moved)
            ts.append(t)
            xs.append(x.copy())
            if stop is not None and stop(t, x):
                break
        h = min(h_max, h * min(5.0, max(0.2, 0.9 * e**-0.2 if e > 0 else 5.0)))
    return Trajectory(np.array(ts), np.array(xs), largest)


def compile_fast_library(folder: str | Path, out: str | Path) -> Path:
    """Compile ``<model>.c`` with the batched entry point (templates/c_runtime/batch.c.j2)."""
    from soagen.emit import render_template

    batch = Path(out).with_suffix(".batch.c")
    batch.write_text(render_template("c_runtime/batch.c.j2"), encoding="utf-8")
    return compile_shared_library(folder, out, extra_sources=(batch,))


class FastFunction:
    """A generated C function called through ctypes with buffers bound once.

    ``f.inputs`` / ``f.outputs`` are the bound numpy buffers: write inputs there and
    ``f.call()`` evaluates with no conversion at all (0.35-1.1 us over the C time in
    the benchmark runs here). ``f(*inputs)`` copies the inputs into the buffers and
    returns views of the outputs (overwritten by the next call: copy what you keep).
    ``f.batch(*inputs)`` evaluates many states in one C loop: an input given as a 2-D
    array (n x size) varies per call, a 1-D one is shared; outputs come back as (n x size)
    arrays.
    """

    def __init__(self, lib_path: str | Path, function: ca.Function) -> None:
        import ctypes

        self._ct = ctypes
        self.lib = ctypes.CDLL(str(lib_path))
        name = function.name()
        self.f = getattr(self.lib, name)
        self.sizes_in = [function.nnz_in(i) for i in range(function.n_in())]
        self.sizes_out = [function.nnz_out(i) for i in range(function.n_out())]
        self.dense_out = [function.size_out(i) for i in range(function.n_out())]
        sz_arg, sz_res, sz_iw, sz_w = (ctypes.c_longlong() for _ in range(4))
        getattr(self.lib, f"{name}_work")(*(ctypes.byref(v) for v in (sz_arg, sz_res, sz_iw,
                                                                         sz_w)))  # fmt: skip
        self.iw = np.zeros(max(1, sz_iw.value), dtype=np.int64)
        self.w = np.zeros(max(1, sz_w.value))
        self.inputs = [np.zeros(max(1, n)) for n in self.sizes_in]
        self.outputs = [np.zeros(max(1, n)) for n in self.sizes_out]
        dp = ctypes.POINTER(ctypes.c_double)
        self.arg = (dp * max(1, sz_arg.value))(*(b.ctypes.data_as(dp) for b in self.inputs))
        self.res = (dp * max(1, sz_res.value))(*(b.ctypes.data_as(dp) for b in self.outputs))
        self.iw_p = self.iw.ctypes.data_as(ctypes.POINTER(ctypes.c_longlong))
        self.w_p = self.w.ctypes.data_as(dp)
        self._in_views = [b[:n] for b, n in zip(self.inputs, self.sizes_in, strict=True)]
        self._out_views = [b[:n] for b, n in zip(self.outputs, self.sizes_out, strict=True)]
        self._call_args = (self.arg, self.res, self.iw_p, self.w_p, 0)

    def call(self) -> None:
        """Evaluate on what is in ``self.inputs`` into ``self.outputs``: no copies at all."""
        if self.f(*self._call_args):
            raise RuntimeError("the generated function reported an error")

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        views = self._in_views
        for i, value in enumerate(args):
            views[i][:] = value
        if self.f(*self._call_args):
            raise RuntimeError("the generated function reported an error")
        return self._out_views

    def batch(self, *args: np.ndarray) -> list[np.ndarray]:
        ct = self._ct
        arrays = [np.ascontiguousarray(a, dtype=float) for a in args]
        n = max((a.shape[0] for a in arrays if a.ndim == 2), default=1)
        dp = ct.POINTER(ct.c_double)
        strides = (ct.c_long * len(arrays))(*(a.shape[1] if a.ndim == 2 else 0 for a in arrays))
        ins = (dp * len(arrays))(*(a.ctypes.data_as(dp) for a in arrays))
        outs_np = [np.zeros((n, max(1, m))) for m in self.sizes_out]
        outs = (dp * len(outs_np))(*(o.ctypes.data_as(dp) for o in outs_np))
        out_strides = (ct.c_long * len(outs_np))(*(o.shape[1] for o in outs_np))
        status = self.lib.soagen_batch(ct.cast(self.f, ct.c_void_p), len(arrays), ins, strides,
                                       len(outs_np), outs, out_strides, ct.c_long(n), self.iw_p,
                                       self.w_p)  # fmt: skip
        if status:
            raise RuntimeError("the generated function reported an error")
        return [o[:, :m] for o, m in zip(outs_np, self.sizes_out, strict=True)]
