"""Stage 7: use a generated model folder: load its functions, compile and load its C.

Nothing here imports the symbolic stages: a model folder written by ``soagen generate``
is used through casadi and the C compiler alone.
"""

from __future__ import annotations

import json
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from soagen.numerics import rk4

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
    return rk4(lambda y: ode(y, u, p).full().ravel(), x, h)


def compile_fast_library(folder: str | Path, out: str | Path) -> Path:
    """Compile ``<model>.c`` with the batched entry point (templates/c_runtime/batch.c.j2)."""
    from soagen.codegen.emit import render_template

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
