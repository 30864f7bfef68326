"""How the generated forward dynamics grows with model size, in one run.

    python3 benchmarks/scaling.py [--sizes 2 4 8 16 30] [--quick]

Two families with a size knob N: an N-link spatial chain (a tree), and two cooperating
N-link arms rigidly holding one load (a closed chain with 6 closure rows; N >= 4 so that
it can move). For each N: the CasADi operation count of ``fd``, the generation time
(building every function of the model), the gcc -O1 compile time of ``fd`` alone, and the
median time of one ``fd`` call in a C loop (-O2) and in the CasADi virtual machine. The
exponents are least-squares slopes of log(value) against log(N), over all sizes and
between the two largest (the asymptotic one: small models have a negative intercept, the
first links being cheap); the operations added per unit of N show whether the growth is
affine. The target is linear growth (exponent 1).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from timing import c_loop_ns, python_ns  # noqa: E402

from soagen.build import build_model, operation_count  # noqa: E402
from soagen.topology import parse_topology  # noqa: E402

AXES = ([0, 0, 1], [0, 1, 0], [1, 0, 0])


def _link(name: str, axis: list[int], offset: tuple[float, float, float], mass: float) -> str:
    ox, oy, oz = offset
    return (
        f"      - {{name: {name}, joint: {{type: revolute, axis: {axis}, actuated: true}}, "
        f"offset: [{ox:.6g}, {oy:.6g}, {oz:.6g}], mass: {mass:.6g}, "
        f"com: [{ox / 2:.6g}, {oy / 2:.6g}, {oz / 2:.6g}], "
        "inertia: {ixx: 0.002, iyy: 0.003, izz: 0.004}}\n"
    )


def chain(n: int) -> str:
    """An N-link chain with axes cycling z, y, x, 1 m long."""
    links = "".join(
        _link(f"l{k}", AXES[k % 3], (0.0, 0.0, 1.0 / n) if k else (0.0, 0.0, 0.0), 1.0)
        for k in range(n)
    )
    return f"name: chain_{n}\narms:\n  - name: arm\n    links:\n{links}"


def two_arms(n: int) -> str:
    """Two N-link arms from y = +-0.5 whose tips hold a load at x = 1 (rigid grasps)."""
    arms = ""
    for side, sign, axes in (("left", 1, (0, 1, 2)), ("right", -1, (0, 2, 1))):
        step = (1.0 / n, -sign * 0.4 / n, 0.0)
        links = "".join(
            _link(f"{side}{k}", AXES[axes[k % 3]], step if k else (0.0, 0.0, 0.0), 1.0)
            for k in range(n)
        )
        tip = f"    tip: {{position: [{step[0]:.6g}, {step[1]:.6g}, 0]}}\n"
        arms += (f"  - name: {side}\n    base: {{position: [0, {sign * 0.5}, 0]}}\n"
                 f"    links:\n{links}{tip}")  # fmt: skip
    load = (
        "loads:\n  - name: box\n    mass: 2.0\n    inertia: {ixx: 0.02, iyy: 0.02, izz: 0.02}\n"
        "    grasps:\n      - {arm: left, position: [0, 0.1, 0]}\n"
        "      - {arm: right, position: [0, -0.1, 0]}\n"
    )
    return f"name: two_arms_{n}\narms:\n{arms}{load}"


def c_timing(fd, tmp: Path) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    """(gcc -O1 compile seconds of fd alone, median ns per call in a C loop at -O2)."""
    name = fd.name()
    fd.generate(f"{name}.c", {"with_header": True})
    for ext in ("c", "h"):
        Path(f"{name}.{ext}").replace(tmp / f"{name}.{ext}")
    t0 = time.perf_counter()
    subprocess.run(["gcc", "-O1", "-c", str(tmp / f"{name}.c"), "-o", str(tmp / "fd.o")],
                   check=True)  # fmt: skip
    compile_s = time.perf_counter() - t0
    return compile_s, c_loop_ns(tmp, name, fd, ["-O2"], repeats=2000)


def vm_ns(fd, repeats: int = 200) -> float:  # type: ignore[no-untyped-def]
    args = [np.full(fd.nnz_in(i), 0.1) for i in range(fd.n_in())]
    return python_ns(lambda: fd(*args), repeats, batches=7)


def exponent(sizes: list[int], values: list[float]) -> float:
    """Slope of log(value) against log(N)."""
    return float(np.polyfit(np.log(sizes), np.log(values), 1)[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[4, 8, 12, 16, 24, 30])
    args = parser.parse_args()
    families = {"N-link chain": chain, "two N-link arms holding a load": two_arms}
    for label, make in families.items():
        print(f"\n{label}")
        print(f"{'N':>4s} {'DOF':>5s} {'fd ops':>9s} {'generate s':>11s} {'gcc -O1 s':>10s} "
              f"{'C us':>9s} {'VM us':>9s}")  # fmt: skip
        table: dict[str, list[float]] = {k: [] for k in ("ops", "gen", "cc", "c", "vm")}
        for n in args.sizes:
            topology = parse_topology(make(n), f"{label} {n}")
            t0 = time.perf_counter()
            fd = build_model(topology).functions["fd"]
            gen = time.perf_counter() - t0
            with tempfile.TemporaryDirectory() as tmp:
                cc, c_ns = c_timing(fd, Path(tmp))
            vm = vm_ns(fd)
            for key, value in zip(table, (operation_count(fd), gen, cc, c_ns, vm), strict=True):
                table[key].append(value)
            print(f"{n:4d} {topology.nv:5d} {operation_count(fd):9d} {gen:11.2f} {cc:10.2f} "
                  f"{c_ns / 1000:9.2f} {vm / 1000:9.1f}", flush=True)  # fmt: skip
        for span, sizes in (("all sizes", args.sizes), ("two largest", args.sizes[-2:])):
            k = len(sizes)
            fits = {key: exponent(sizes, values[-k:]) for key, values in table.items()}
            print(f"exponents (log-log slope, {span}): ops {fits['ops']:.2f}, generation "
                  f"{fits['gen']:.2f}, compile {fits['cc']:.2f}, C call {fits['c']:.2f}, "
                  f"VM call {fits['vm']:.2f}")  # fmt: skip
        ops, sizes = table["ops"], args.sizes
        per_n = [(ops[i + 1] - ops[i]) / (sizes[i + 1] - sizes[i]) for i in range(len(ops) - 1)]
        print("operations added per unit of N: " + ", ".join(f"{v:.0f}" for v in per_n))


if __name__ == "__main__":
    main()
