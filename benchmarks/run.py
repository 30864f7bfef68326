"""The whole benchmark suite in one run; writes docs/benchmarks.md and its plot.

    python3 -m pip install -e ".[test,bench]" && python3 benchmarks/run.py   # about 25 min

Runs benchmarks/peers.py (the four systems against their peers), benchmarks/vehicle.py
(the four-wheel vehicle, one C function per generated function and split into pieces) and
benchmarks/scaling.py (the size families), then renders benchmarks/report.md.j2 with the
figures, the machine, the versions and the date into docs/benchmarks.md, and the scaling
panels into docs/benchmarks_scaling.png; the raw figures go to docs/benchmarks.json, from
which ``--render`` writes the document again without measuring (after editing the
template). ``--quick`` (fewer repetitions and sizes) is for trying the suite, not for the
document.
"""

from __future__ import annotations

import argparse
import datetime
import importlib.metadata
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import jinja2

sys.path.insert(0, str(Path(__file__).resolve().parent))
import peers
import scaling
import vehicle
from timing import ROOT

from soagen.codegen.split import MAX_PIECE_INSTRUCTIONS

DOC = ROOT / "docs" / "benchmarks.md"
PLOT = ROOT / "docs" / "benchmarks_scaling.png"
PACKAGES = ("casadi", "numpy", "sympy", "pin", "mujoco", "soagen")


def machine() -> dict[str, str]:
    """CPU, cores, memory, OS, compiler and package versions, and the commit measured."""
    cpu = "unknown CPU"
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        found = re.search(r"model name\s*:\s*(.+)", cpuinfo.read_text())
        cpu = found.group(1).strip() if found else cpu
    memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    gcc = subprocess.run(["gcc", "--version"], capture_output=True, text=True).stdout
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True, cwd=ROOT).stdout.strip()  # fmt: skip
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                           capture_output=True, text=True, cwd=ROOT).stdout.strip()  # fmt: skip
    commit = f"{commit} with uncommitted changes" if commit and dirty else commit
    versions = []
    for name in PACKAGES:
        try:
            versions.append(f"{name} {importlib.metadata.version(name)}")
        except importlib.metadata.PackageNotFoundError:
            versions.append(f"{name} (not installed)")
    return {
        "cpu": cpu,
        "cores": str(os.cpu_count()),
        "memory": f"{memory:.0f} GiB",
        "os": platform.platform(),
        "gcc": gcc.splitlines()[0] if gcc else "gcc (not found)",
        "python": platform.python_version(),
        "packages": ", ".join(versions),
        "commit": commit or "unknown",
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
    }


def canonical(label: str) -> str:
    """A peer table row for a run's label (trees and closed chains name their peers apart)."""
    label = re.sub(r" \(derivation [^)]*\)", "", label)
    label = label.replace("(numpy KKT)", "(numpy)").replace("(numpy tree)", "(numpy)")
    for pin in ("pin.", "pinocchio::"):
        label = re.sub(rf"{re.escape(pin)}(aba|constraintDynamics)",
                       f"{pin}aba / {pin}constraintDynamics", label)  # fmt: skip
    return label


def ratio(value: float) -> str:
    """A ratio with three significant digits, without exponents."""
    return f"{value:.0f}x" if value >= 100 else f"{value:.3g}x"


def peer_table(runs: list[peers.SystemRun]) -> list[list[str]]:
    """Rows [implementation, figure per system]: the reference in us, the others as ratios."""
    order: list[str] = []
    cells: dict[str, dict[str, float | None]] = {}
    for run in runs:
        for label, ns in run.rows:
            key = canonical(label)
            if key not in cells:
                order.append(key)
                cells[key] = {}
            cells[key][run.name] = ns
    table = []
    for i, key in enumerate(order):
        row = [key]
        for run in runs:
            ns, ref = cells[key].get(run.name), run.rows[0][1]
            assert ref is not None
            row.append("n/a" if ns is None else f"**{ns / 1000:.3g} us**" if i == 0
                       else ratio(ns / ref))  # fmt: skip
        table.append(row)
    return table


def targets(runs: list[peers.SystemRun], cars: list[vehicle.VehicleRun]) -> list[list[str]]:
    """Each performance target of issue 6 with the ratios measured in this run."""
    closed = [r for r in runs if r.name in ("two_arms_box", "three_arms_load")]
    by = {r.name: r for r in runs}

    def ratios(peer: str) -> str:
        values = []
        for r in closed:
            ns = r.ns(peer)
            values.append(f"{r.rows[0][1] / ns:.2f}x" if ns else "n/a")  # type: ignore[operator]
        return " / ".join(values)

    def met(ok: bool) -> str:
        return "met" if ok else "**not met**"

    def closed_ok(peer: str) -> bool:
        peer_ns = [r.ns(peer) for r in closed]
        return all(ns and r.rows[0][1] <= 0.2 * ns for r, ns in zip(closed, peer_ns, strict=True))  # type: ignore[operator]

    limit = [r.rows[0][1] / r.limit_ns for r in runs]  # type: ignore[operator]
    binding = [(r.ns("generated C from Python") or 0) - r.rows[0][1] for r in runs]  # type: ignore[operator]
    whole = next(c for c in cars if not c.split_above)
    cart = by["two_wheeled_cart"].generation_s
    names = " / ".join(r.name for r in runs)
    return [
        ["closed chains (box / three arms): C at <= 0.2x Pinocchio C++ constraintDynamics",
         ratios("pinocchio::"), met(closed_ok("pinocchio::"))],
        ["closed chains (box / three arms): C at <= 0.2x MuJoCo mj_forward",
         ratios("MuJoCo"), met(closed_ok("MuJoCo"))],
        [f"generated code within 2x of its op-count limit ({names})",
         " / ".join(f"{v:.2f}x" for v in limit), met(max(limit) <= 2)],
        [f"Python binding overhead <= 1 us (FastFunction.call - C loop; {names})",
         " / ".join(f"{v / 1000:.2f} us" for v in binding), met(max(binding) <= 1000)],
        ["cart generation < 5 s", f"{cart:.2f} s", met(cart < 5)],
        ["vehicle generation < 60 s", f"{whole.generation_s:.2f} s", met(whole.generation_s < 60)],
        ["vehicle compile (gcc -O2) < 60 s",
         " / ".join(f"{c.compile_s['-O2']:.1f} s" + (" split" if c.split_above else "")
                    for c in cars), met(whole.compile_s["-O2"] < 60)],
    ]  # fmt: skip


def render(fields: dict[str, object]) -> str:
    """benchmarks/report.md.j2 with ``fields`` (and the ``ratio`` formatter)."""
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(Path(__file__).resolve().parent),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        autoescape=False,
    )
    env.filters["ratio"] = ratio
    return env.get_template("report.md.j2").render(**fields)


@dataclass
class Measurements:
    """Everything one run measured: what docs/benchmarks.json holds."""

    machine: dict[str, str]
    quick: bool
    throughput: float
    """Scalar operations per second of this CPU (Gop/s)."""
    pin_built: bool
    systems: list[peers.SystemRun]
    cars: list[vehicle.VehicleRun]
    families: list[scaling.Family]

    def save(self, path: Path) -> None:
        path.write_text(json.dumps(asdict(self), indent=1) + "\n", encoding="utf-8")

    @classmethod
    def load(cls, path: Path) -> Measurements:
        data = json.loads(path.read_text(encoding="utf-8"))
        for key, kind in (("systems", peers.SystemRun), ("cars", vehicle.VehicleRun),
                          ("families", scaling.Family)):  # fmt: skip
            data[key] = [kind(**item) for item in data[key]]
        for item in [*data["systems"], *data["cars"]]:
            item.rows = [tuple(row) for row in item.rows]
        return cls(**data)


def measure(quick: bool) -> Measurements:
    """Run peers, the vehicle (whole and split) and the scaling families, with progress."""
    say = lambda msg: print(f"[bench] {msg}", file=sys.stderr, flush=True)  # noqa: E731
    info = machine()
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        throughput = peers.scalar_throughput(tmp)
        say(f"scalar throughput {throughput / 1e9:.2f} Gop/s; building the Pinocchio C++ loop")
        pin_exe = peers.build_pinocchio_loop(tmp)
        runs = []
        for name in peers.SYSTEMS:
            say(f"peers: {name}")
            runs.append(peers.run_system(name, tmp, throughput, quick, pin_exe))
            say(peers.report(runs[-1]))
    cars = []
    for split in (0, MAX_PIECE_INSTRUCTIONS):
        say(f"vehicle{f', split above {split}' if split else ''}")
        cars.append(vehicle.measure(split, numeric=not split))
        say(vehicle.report(cars[-1]))
    sizes = [4, 8, 16] if quick else [4, 8, 12, 16, 24, 30]
    families = scaling.measure(sizes, MAX_PIECE_INSTRUCTIONS, progress=say)
    return Measurements(info, quick, throughput / 1e9, pin_exe is not None, runs, cars, families)


def measure_systems(m: Measurements, names: list[str], quick: bool) -> None:
    """Measure ``names`` against their peers in one run; put them into ``m`` in SYSTEMS order.

    Each gets ``measured`` (this run's date and commit): its ratios come from this run, the
    rest of the document from the saved one.
    """
    info = machine()
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        throughput = peers.scalar_throughput(tmp)
        pin_exe = peers.build_pinocchio_loop(tmp)
        fresh = {}
        for name in names:
            print(f"[bench] peers: {name}", file=sys.stderr, flush=True)
            run_ = peers.run_system(name, tmp, throughput, quick, pin_exe)
            run_.measured = f"{info['date']}, commit {info['commit']}"
            fresh[name] = run_
            print(f"[bench] {peers.report(run_)}", file=sys.stderr, flush=True)
    kept = {s.name: s for s in m.systems}
    kept.update(fresh)
    m.systems = [kept[name] for name in peers.SYSTEMS if name in kept]


def measured_apart(systems: list[peers.SystemRun]) -> str:
    """The note on systems measured apart from the run ('' for none), blank line first."""
    apart = [f"- {s.name}: {s.measured}" for s in systems if s.measured]
    if not apart:
        return ""
    head = ("\nMeasured apart from the rest of this run (`benchmarks/run.py --systems`), each "
            "column's ratios\nand op-count limit from its own run:\n")  # fmt: skip
    return head + "\n".join(apart) + "\n"


def write_report(m: Measurements, out: Path) -> Path:
    """Render the measurements into ``out`` and the scaling plot beside it; the plot's path."""
    plot = out.with_name(PLOT.name)
    scaling.plot(m.families, plot)
    fields = {
        **{k: getattr(m, k) for k in ("machine", "quick", "throughput", "pin_built")},
        "cars": m.cars,
        "families": m.families,
        "systems": m.systems,
        "peer_table": peer_table(m.systems),
        "targets": targets(m.systems, m.cars),
        "split": MAX_PIECE_INSTRUCTIONS,
        "scaling_tables": scaling.markdown(m.families),
        "plot": plot.name,
        "measured_apart": measured_apart(m.systems),
    }
    out.write_text(render(fields), encoding="utf-8")
    return plot


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions and sizes")
    parser.add_argument("--out", type=Path, default=DOC, help="the Markdown file to write")
    parser.add_argument(
        "--render", action="store_true", help="measure nothing: render the saved figures again"
    )
    parser.add_argument(
        "--systems",
        nargs="+",
        choices=list(peers.SYSTEMS),
        help="measure only these systems against their peers, keep the saved rest",
    )
    args = parser.parse_args()
    data = args.out.with_suffix(".json")
    if args.systems:
        measurements = Measurements.load(data)
        measure_systems(measurements, args.systems, args.quick)
    else:
        measurements = Measurements.load(data) if args.render else measure(args.quick)
    if not args.render:
        measurements.save(data)
    plot = write_report(measurements, args.out)
    print(f"[bench] wrote {args.out}, {data} and {plot}", file=sys.stderr)


if __name__ == "__main__":
    main()
