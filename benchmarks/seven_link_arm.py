"""One forward-dynamics call of the 7-link arm: generated C vs Pinocchio, in one run.

    python3 benchmarks/seven_link_arm.py

Generates examples/seven_link_arm.yaml, compiles its C with a C timing loop (gcc -O2 and
-O3 -march=native), and times pin.aba on the same model (tests/reference/pin_model.py)
from Python, plus the CasADi virtual machine and the numpy reference. Prints medians over
21 batches and every figure as a ratio to the generated C at -O2.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from soagen.emit import render_template  # noqa: E402
from soagen.numeric import NumericModel  # noqa: E402
from soagen.pipeline import generate  # noqa: E402
from soagen.runtime import FastFunction, compile_fast_library, load_model  # noqa: E402
from soagen.topology import load_topology  # noqa: E402
from tests.reference.pin_model import build_pin_reference  # noqa: E402

TOPOLOGY = ROOT / "examples" / "seven_link_arm.yaml"


def c_loop_ns(folder: Path, function: str, inputs: list[int], flags: list[str]) -> float:
    """Median ns per call of ``function`` in a compiled C loop."""
    name = load_model(folder).info["name"]
    src = folder / "bench.c"
    src.write_text(
        render_template(
            "bench_loop.c.j2", header=f"{name}.h", function=function, inputs=inputs, repeats=20000
        )
    )
    exe = folder / "bench"
    subprocess.run(
        ["gcc", "-std=c99", *flags, str(src), str(folder / f"{name}.c"), "-o", str(exe), "-lm"],
        check=True,
    )
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    return statistics.median(float(v) for v in out.split())


def python_loop_ns(call, repeats: int = 2000) -> float:  # type: ignore[no-untyped-def]
    """Median ns per call of a Python callable over 21 batches."""
    batches = []
    for _ in range(21):
        t0 = time.perf_counter_ns()
        for _ in range(repeats):
            call()
        batches.append((time.perf_counter_ns() - t0) / repeats)
    return statistics.median(batches)


def main() -> None:
    import pinocchio as pin

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "seven_link_arm"
        generate(TOPOLOGY, folder)
        model = load_model(folder)
        fd = model.functions["fd"]
        inputs = [fd.nnz_in(i) for i in range(fd.n_in())]
        c_o2 = c_loop_ns(folder, fd.name(), inputs, ["-O2"])
        c_o3 = c_loop_ns(folder, fd.name(), inputs, ["-O3", "-march=native"])
        topology = load_topology(TOPOLOGY)
        ref = build_pin_reference(topology)
        data = ref.model.createData()
        q, qd, tau = np.full(7, 0.1), np.full(7, 0.2), np.full(7, 0.3)
        pin_ns = python_loop_ns(lambda: pin.aba(ref.model, data, q, qd, tau))
        p = model.parameter_defaults
        vm_ns = python_loop_ns(lambda: fd(q, qd, tau, p), 500)
        fast = FastFunction(compile_fast_library(folder, folder / "libfast.so"), fd)
        for buffer, value in zip(fast.inputs, (q, qd, tau, p), strict=True):
            buffer[: len(value)] = value
        ctypes_ns = python_loop_ns(fast.call, 20000)
        batch_states = np.tile(q, (20000, 1))
        t0 = time.perf_counter_ns()
        fast.batch(batch_states, qd, tau, np.asarray(p))
        batch_ns = (time.perf_counter_ns() - t0) / 20000
        num = NumericModel(topology)
        np_ns = python_loop_ns(lambda: num.forward_dynamics(q, qd, tau), 50)
    rows = [
        ("soagen generated C, C loop, gcc -O2", c_o2),
        ("soagen generated C, C loop, gcc -O3 -march=native", c_o3),
        ("soagen C via ctypes, buffers bound once (FastFunction.call)", ctypes_ns),
        ("soagen C batched, per state (FastFunction.batch, 20000)", batch_ns),
        ("Pinocchio pin.aba, called from Python", pin_ns),
        ("CasADi virtual machine, called from Python", vm_ns),
        ("soagen.numeric (numpy reference)", np_ns),
    ]
    print(
        f"forward dynamics of {topology.name} ({topology.nv} DOF), "
        f"{fd.n_instructions()} CasADi instructions"
    )
    print(f"{'implementation':60s} {'median':>12s} {'ratio to C -O2':>15s}")
    for label, ns in rows:
        print(f"{label:60s} {ns / 1000:9.3f} us {ns / c_o2:14.1f}x")


if __name__ == "__main__":
    main()
