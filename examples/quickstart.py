"""Quick start: use a generated model folder without soagen's symbolic stages.

    soagen generate examples/seven_link_arm.yaml --out out/seven_link_arm
    python3 examples/quickstart.py out/seven_link_arm

Loads the saved CasADi functions, compiles the generated C with gcc and loads it back,
evaluates the forward dynamics both ways, and integrates 1 s of unactuated motion with
fixed-step RK4, printing the total energy (the arm has joint dampers, so it decreases).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from soagen.runtime.model import compile_shared_library, load_compiled, load_model, rk4_step


def main(folder: str) -> None:
    model = load_model(folder)
    n, p = model.info["sizes"]["q"], model.parameter_defaults
    with tempfile.TemporaryDirectory() as tmp:
        lib = compile_shared_library(folder, Path(tmp) / "libmodel.so")
        compiled = load_compiled(folder, lib)
        q, qd = np.full(n, 0.3), np.zeros(n)
        tau = np.zeros(model.info["sizes"]["tau"])
        qdd_casadi = model.functions["fd"](q, qd, tau, p).full().ravel()
        qdd_c = compiled["fd"](q, qd, tau, p).full().ravel()
    print(f"{model.info['name']}: {n} DOF; joints {', '.join(model.info['names']['q'])}")
    print("qdd at q = 0.3 rad (CasADi):", np.array2string(qdd_casadi, precision=4))
    print(f"generated C differs by {np.abs(qdd_c - qdd_casadi).max():.1e}")
    x, h = np.concatenate([q, qd]), 1e-3
    energy = model.functions["energy"]
    for step in range(1001):
        if step % 250 == 0:
            kin, pot = (float(v) for v in energy(x[:n], x[n:], p))
            print(f"t = {step * h:4.2f} s  E = {kin + pot:10.5f} J")
        x = rk4_step(model.functions["ode"], x, tau, p, h)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "generated/seven_link_arm")
