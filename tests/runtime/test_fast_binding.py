"""The ctypes binding of the generated C (FastFunction): single calls and the batch loop."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from soagen.runtime.model import FastFunction, compile_fast_library, load_model
from tests.conftest import GENERATED


def test_fast_binding_and_batch_equal_casadi(tmp_path: Path) -> None:
    folder = GENERATED / "two_arms_box"
    model = load_model(folder)
    lib = compile_fast_library(folder, tmp_path / "libbox.so")
    fd, wrenches = (FastFunction(lib, model.functions[k]) for k in ("fd", "grasp_wrenches"))
    rng = np.random.default_rng(0)
    p = np.array(model.parameter_defaults)
    Q, QD, TAU = rng.normal(size=(3, 50, 12))
    for q, qd, tau in zip(Q[:5], QD[:5], TAU[:5], strict=True):
        expected = model.functions["fd"](q, qd, tau, p).full().ravel()
        np.testing.assert_allclose(fd(q, qd, tau, p)[0], expected, rtol=1e-15, atol=1e-15)
    batch = fd.batch(Q, QD, TAU, p)[0]
    states = zip(Q, QD, TAU, strict=True)
    loop = np.array([model.functions["fd"](*s, p).full().ravel() for s in states])
    np.testing.assert_allclose(batch, loop, rtol=1e-15, atol=1e-15)
    W = wrenches.batch(Q, QD, TAU, p)[0]  # 6 x 2 output, column-major per state
    expected = model.functions["grasp_wrenches"](Q[3], QD[3], TAU[3], p).full()
    np.testing.assert_allclose(W[3].reshape(2, 6).T, expected, rtol=1e-15, atol=1e-15)
