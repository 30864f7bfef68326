"""The C runtime (templates/c_runtime): builds with make/gcc, matches the Python runtime.

Seven-link arm, 0.5 s, constant inputs: the C RK4 trajectory (dt = 1 ms) equals a Python
RK4 on the saved CasADi ode to 1e-12 and the adaptive Python runtime (rtol 1e-11) to 1e-6
(seen 6.8e-9: RK4's own error at 1 ms).

Every example, under gcc's AddressSanitizer and UndefinedBehaviorSanitizer (any report
fails the run), 0.05 s from rest at q = 0 with dt = 0.2 ms: closed chains stay on their
closure (residual <= 1e-10, G qd <= 1e-10) and the trajectory equals the adaptive Python
runtime's to 1e-4 of the state's size (seen <= 2e-5 on the four-wheel vehicle, 6e-8 on
two arms holding a box: RK4's error; the two runtimes project in the same way).
"""

from __future__ import annotations

import csv
import subprocess
from pathlib import Path

import numpy as np
import pytest

from soagen.pipeline import generate
from soagen.runtime.integrate import simulate
from soagen.runtime.model import load_model
from tests.conftest import EXAMPLES


def test_c_runtime_matches_python(tmp_path: Path) -> None:
    folder = tmp_path / "arm"
    generate(EXAMPLES / "seven_link_arm.yaml", folder, target="c-runtime")
    subprocess.run(["make", "-s"], cwd=folder, check=True, capture_output=True)
    x0 = np.zeros(14)
    x0[1], x0[3] = 0.8, -0.5
    u, p = np.array([0, 5.0, 0, 0, 0, 0, 0]), [2.0, 0.8, 0.3]
    run = folder / "run.txt"
    run.write_text(f"dt 0.001\nt_end 0.5\nevery 50\nx0 {' '.join(map(str, x0))}\n"
                   f"u {' '.join(map(str, u))}\np {' '.join(map(str, p))}\n")  # fmt: skip
    subprocess.run([str(folder / "simulate"), str(run), str(folder / "out.csv")], check=True)
    with open(folder / "out.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:3] == ["t", "link1", "link2"]
    data = np.array(rows[1:], dtype=float)
    assert data[-1, 0] == 0.5
    ode = load_model(folder).functions["ode"]
    x, h = x0.copy(), 1e-3
    for _ in range(500):
        k1 = ode(x, u, p).full().ravel()
        k2 = ode(x + h / 2 * k1, u, p).full().ravel()
        k3 = ode(x + h / 2 * k2, u, p).full().ravel()
        k4 = ode(x + h * k3, u, p).full().ravel()
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(data[-1, 1:], x, rtol=1e-12, atol=1e-12)
    adaptive = simulate(load_model(folder), x0, 0.5, lambda _t, _x: u, p, rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(data[-1, 1:], adaptive.x[-1], rtol=1e-6, atol=1e-6)


def test_c_runtime_rejects_a_bad_run_file(tmp_path: Path) -> None:
    folder = tmp_path / "dp"
    generate(EXAMPLES / "double_pendulum.yaml", folder, target="c-runtime")
    subprocess.run(["make", "-s"], cwd=folder, check=True, capture_output=True)
    (folder / "run.txt").write_text("x0 1 2\n")
    run = subprocess.run([str(folder / "simulate"), str(folder / "run.txt"), "o.csv"],
                         capture_output=True, text=True)  # fmt: skip
    assert run.returncode == 2 and "'x0' needs 4 values" in run.stderr


SANITIZE = (
    "-std=c99 -O0 -g -Wall -Wextra -pedantic -Werror -Wno-unused-parameter "
    "-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer"
)


@pytest.mark.parametrize("example", sorted(p.stem for p in EXAMPLES.glob("*.yaml")))
def test_c_runtime_under_sanitizers_matches_python(example: str, tmp_path: Path) -> None:
    folder = tmp_path / example
    generate(EXAMPLES / f"{example}.yaml", folder, target="c-runtime")
    build = subprocess.run(["make", "-s", f"CFLAGS={SANITIZE}"], cwd=folder,
                           capture_output=True, text=True, timeout=600)  # fmt: skip
    assert build.returncode == 0, build.stderr[-3000:]
    model = load_model(folder)
    sizes, p = model.info["sizes"], model.parameter_defaults
    x0 = np.zeros(sizes["x"])
    run = folder / "run.txt"
    run.write_text(f"dt 0.0002\nt_end 0.05\nevery 25\nx0 {' '.join(['0'] * sizes['x'])}\n"
                   f"u {' '.join(['0'] * sizes['tau'])}\n"
                   f"p {' '.join(f'{v:.17g}' for v in p)}\n")  # fmt: skip
    sim = subprocess.run([str(folder / "simulate"), str(run), str(folder / "out.csv")],
                         capture_output=True, text=True, timeout=120)  # fmt: skip
    assert sim.returncode == 0 and "runtime error" not in sim.stderr, sim.stderr[-3000:]
    with open(folder / "out.csv", newline="") as fh:
        data = np.array(list(csv.reader(fh))[1:], dtype=float)
    assert data[-1, 0] == pytest.approx(0.05) and np.isfinite(data).all()
    ref = simulate(model, x0, 0.05, p=p, rtol=1e-11, atol=1e-11)
    scale = 1.0 + np.abs(ref.x).max()
    np.testing.assert_allclose(data[0, 1:], ref.x[0], rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(data[-1, 1:], ref.x[-1], rtol=0, atol=1e-4 * scale)
    if "closure" in model.functions:
        n_q = sizes["q"]
        for row in data[:, 1:]:
            residual, G = (v.full() for v in model.functions["closure"](row[:n_q], p))
            assert np.abs(residual).max() <= 1e-10
            assert np.abs(G @ row[n_q:]).max() <= 1e-10 * scale
