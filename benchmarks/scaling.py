"""How the generated forward dynamics grows with model size, in one run.

    python3 benchmarks/scaling.py [--sizes 4 8 16 30] [--split-above OPS] [--plot FILE.png]

Two families with a size knob N: an N-link spatial chain (a tree), and two cooperating
N-link arms rigidly holding one load (a closed chain with 6 closure rows; N >= 4 so that
it can move). For each N: the CasADi operation count of ``fd``; the generation time
(building every function of the model, the lowest of three); the gcc -O1 compile time of
``fd`` alone; the median time of one ``fd`` call in a C loop (-O2; timing.c_loop_ns) and
in the CasADi virtual machine; the compile and C-loop times again with the model
generated with ``split_above`` (pieces of about that many operations, soagen.codegen.split). The
exponents are least-squares slopes of log(value) against log(N), over all sizes and
between the two largest (the asymptotic one: small models have a negative intercept, the
first links being cheap); the operations added per unit of N show whether the growth is
affine. The target is linear growth.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from timing import c_loop_ns, python_ns  # noqa: E402

from soagen.codegen.build import build_model, operation_count  # noqa: E402
from soagen.codegen.split import MAX_PIECE_INSTRUCTIONS  # noqa: E402
from soagen.model.parse import parse_topology  # noqa: E402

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


COLUMNS = {
    "ops": "fd ops",
    "gen": "generation s",
    "cc": "gcc -O1 s",
    "c": "C us",
    "vm": "VM us",
    "cc_split": "gcc -O1 s, split",
    "c_split": "C us, split",
}
"""Measured columns; ``*_split`` with the model generated with split_above."""
FAMILIES = {"N-link chain": chain, "two N-link arms holding a load": two_arms}


@dataclass
class Family:
    """One family's measurements: a column of values per :data:`COLUMNS` key, per size."""

    label: str
    sizes: list[int]
    dof: list[int] = field(default_factory=list)
    values: dict[str, list[float]] = field(default_factory=lambda: {k: [] for k in COLUMNS})

    def fits(self, last: int | None = None) -> dict[str, float]:
        """Log-log slopes over all sizes, or over the ``last`` largest."""
        k = last or len(self.sizes)
        return {key: exponent(self.sizes[-k:], v[-k:]) for key, v in self.values.items()}

    def per_n(self) -> list[float]:
        """Operations added per unit of N between neighbouring sizes."""
        ops, n = self.values["ops"], self.sizes
        return [(ops[i + 1] - ops[i]) / (n[i + 1] - n[i]) for i in range(len(ops) - 1)]


def measure(sizes: list[int], split_above: int, progress=print) -> list[Family]:  # type: ignore[no-untyped-def]
    """Every family at every size: ops, generation, compile and call times."""
    families = []
    for label, make in FAMILIES.items():
        family = Family(label, sizes)
        for n in sizes:
            topology = parse_topology(make(n), f"{label} {n}")
            gen = float("inf")
            for _ in range(3):  # the lowest of three: the machine sometimes slows a whole run
                t0 = time.perf_counter()
                fd = build_model(topology).functions["fd"]
                gen = min(gen, time.perf_counter() - t0)
            pieces = build_model(topology, split_above=split_above).functions["fd"]
            with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
                cc, c_ns = c_timing(fd, Path(a))
                cc_split, c_split = c_timing(pieces, Path(b))
            row = (operation_count(fd), gen, cc, c_ns / 1000, vm_ns(fd) / 1000, cc_split,
                   c_split / 1000)  # fmt: skip
            for key, value in zip(COLUMNS, row, strict=True):
                family.values[key].append(value)
            family.dof.append(topology.nv)
            progress(f"{label}, N = {n}: " + ", ".join(
                f"{COLUMNS[k]} {v[-1]:.4g}" for k, v in family.values.items()))  # fmt: skip
        families.append(family)
    return families


def markdown(families: list[Family]) -> str:
    """The families as Markdown tables, with the fitted exponents under each."""
    out = []
    for f in families:
        out += [f"**{f.label}**", "", "| N | DOF | " + " | ".join(COLUMNS.values()) + " |",
                "| --- " * (len(COLUMNS) + 2) + "|"]  # fmt: skip
        for i, n in enumerate(f.sizes):
            cells = [f"{f.values[k][i]:.0f}" if k == "ops" else f"{f.values[k][i]:.3g}"
                     for k in COLUMNS]  # fmt: skip
            out.append(f"| {n} | {f.dof[i]} | " + " | ".join(cells) + " |")
        for span, fits in (("all sizes", f.fits()), ("two largest", f.fits(2))):
            out.append("")
            out.append(f"Exponents ({span}): " + ", ".join(
                f"{COLUMNS[k]} {v:.2f}" for k, v in fits.items()))  # fmt: skip
        out += [
            "",
            "Operations added per unit of N: " + ", ".join(f"{v:.0f}" for v in f.per_n()),
            "",
        ]
    return "\n".join(out)


def plot(families: list[Family], path: Path) -> None:
    """Log-log panels of operations, generation time and C call time against N."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = (("ops", "fd operations"), ("gen", "generation (s)"), ("c", "C call, -O2 (us)"),
              ("cc", "gcc -O1 of fd (s)"))  # fmt: skip
    fig, axes = plt.subplots(1, len(panels), figsize=(16, 3.8))
    for ax, (key, title) in zip(axes, panels, strict=True):
        for f in families:
            slope = f.fits(2)[key]
            ax.loglog(f.sizes, f.values[key], "o-", label=f"{f.label} (slope {slope:.2f})")
            if key in ("c", "cc"):
                split = f.values[f"{key}_split"]
                ax.loglog(f.sizes, split, "x--", label=f"{f.label}, split "
                          f"(slope {f.fits(2)[f'{key}_split']:.2f})")  # fmt: skip
        n = np.array(families[0].sizes, dtype=float)
        ref = families[-1].values[key][0] * n / n[0]
        ax.loglog(n, ref, ":", color="grey", label="linear")
        ax.set_title(title)
        ax.set_xlabel("N")
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[4, 8, 12, 16, 24, 30])
    parser.add_argument("--split-above", type=int, default=MAX_PIECE_INSTRUCTIONS)
    parser.add_argument("--plot", type=Path, help="write the log-log panels to this PNG")
    args = parser.parse_args()
    families = measure(args.sizes, args.split_above)
    print(markdown(families))
    if args.plot:
        plot(families, args.plot)


if __name__ == "__main__":
    main()
