"""Timing helpers of the benchmark scripts: medians in ns per call.

A generated function in a C loop, a Python callable, gcc on a model's C, and generation.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import casadi as ca

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from soagen.codegen.emit import render_template  # noqa: E402


def c_loop_ns(
    folder: Path,
    stem: str,
    function: ca.Function,
    flags: list[str],
    repeats: int = 5000,
    model_object: Path | None = None,
    runs: int = 3,
    values: Sequence[Sequence[float]] | None = None,
) -> float:
    """Median ns per call of ``function`` in a C timing loop (templates/bench_loop.c.j2).

    Compiled with ``flags`` from ``folder/stem.c`` and its header, or linked to
    ``model_object`` (that C already compiled, when compiling it again takes long). The
    loop prints 21 batch means of ``repeats`` calls; their median is taken in each of
    ``runs`` runs of the program, and the lowest of those is returned: on this shared
    machine a whole run is sometimes slowed 2-3x, which one median does not reject.
    ``values`` are the inputs to call it at (the state the peers are timed at: the time
    of transcendental functions depends on their arguments); None: 0.1 + 0.01 i.
    """
    inputs = [function.nnz_in(i) for i in range(function.n_in())]
    literals = [[repr(float(v)) for v in vs] for vs in values] if values is not None else []
    loop = render_template("bench_loop.c.j2", header=f"{stem}.h", function=function.name(),
                           inputs=inputs, repeats=repeats, values=literals)  # fmt: skip
    src, exe = folder / "bench.c", folder / "bench"
    src.write_text(loop)
    model = model_object or folder / f"{stem}.c"
    subprocess.run(["gcc", "-std=c99", *flags, f"-I{folder}", str(src), str(model), "-o",
                    str(exe), "-lm"], check=True)  # fmt: skip
    medians = []
    for _ in range(runs):
        out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
        medians.append(statistics.median(float(v) for v in out.split()))
    return min(medians)


def compile_object(folder: Path, stem: str, flags: str) -> tuple[Path, float]:
    """The model's C compiled to an object file with ``flags``: (path, seconds)."""
    obj = folder / f"{stem}{flags.replace('-', '_').replace(' ', '').replace('=', '_')}.o"
    t0 = time.perf_counter()
    subprocess.run(["gcc", "-std=c99", *flags.split(), "-fPIC", "-c", str(folder / f"{stem}.c"),
                    "-o", str(obj)], check=True)  # fmt: skip
    return obj, time.perf_counter() - t0


def generation_cost(topology_file: Path, out: Path, split_above: int = 0) -> tuple[float, float]:
    """(seconds, peak resident MiB) of ``soagen generate`` in a fresh process."""
    code = (
        "import resource, sys, time\n"
        "from soagen.pipeline import generate\n"
        "t0 = time.perf_counter()\n"
        f"generate(sys.argv[1], sys.argv[2], split_above={split_above})\n"
        "print(time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n"
    )
    res = subprocess.run([sys.executable, "-c", code, str(topology_file), str(out)],
                         check=True, capture_output=True, text=True).stdout.split()  # fmt: skip
    return float(res[0]), float(res[1]) / 1024


def python_ns(call: Callable[[], object], repeats: int, batches: int = 15, runs: int = 3) -> float:
    """Ns per call: the lowest of ``runs`` medians over ``batches`` batches of ``repeats``.

    After one warm-up call; the lowest of several medians, as for the C loops
    (:func:`c_loop_ns`), so that every implementation is measured by the same rule.
    """
    call()
    medians = []
    for _ in range(runs):
        times = []
        for _ in range(batches):
            t0 = time.perf_counter_ns()
            for _ in range(repeats):
                call()
            times.append((time.perf_counter_ns() - t0) / repeats)
        medians.append(statistics.median(times))
    return min(medians)
