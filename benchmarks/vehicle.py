"""The four-wheel vehicle at scale: generation, compilation and one ODE evaluation.

    python3 benchmarks/vehicle.py [--split-above OPS]   # about 3 minutes (gcc dominates)

Measured in one run on this machine: ``soagen generate`` time and peak memory (a fresh
process), gcc -O1 / -O2 / -O3 -march=native compile time of the model's C, the operation
counts of ``fd`` and ``ode``, and one evaluation of the state-space right-hand side
x_dot = ode(x, u, p) (x = [q; qd], 80 entries; eq. 43 over all joints) at a consistent
state at 10 m/s:

* the generated C in a C loop (gcc -O2, the reference of every ratio; -O3 -march=native);
* the same C from Python (soagen.runtime.model.FastFunction, buffers bound once; its batched
  entry point, per state) and through ``casadi.external``;
* the CasADi Function in CasADi's virtual machine (one call from Python; ``map(100)``);
* soagen's independent numerical solution (numpy KKT: soagen.reference.numeric_closure forward
  dynamics and the tree's contact rates).

Medians; the ratios are to the generated C of the same run.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import ROOT, c_loop_ns, compile_object, generation_cost, python_ns

from soagen.codegen.build import operation_count
from soagen.codegen.emit import render_template
from soagen.model.parse import load_topology
from soagen.pipeline import generate
from soagen.reference.numeric_closure import ClosedChainNumeric
from soagen.runtime.integrate import ClosureProjection
from soagen.runtime.model import FastFunction, load_model

TOPOLOGY = ROOT / "examples" / "four_wheel_vehicle.yaml"


def rolling_state(model, topology, speed: float) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    """A consistent state at rest on its tires, rolling straight at ``speed`` (m/s)."""
    names = model.info["names"]
    q = np.zeros(len(names["q"]))
    corners = {"fl": (1.1, 0.75, -0.019), "fr": (1.1, -0.75, -0.019),
               "rl": (-1.5, 0.75, -0.0144), "rr": (-1.5, -0.75, -0.0144)}  # fmt: skip
    for w, (x, y, dz) in corners.items():
        q[names["q"].index(f"{w}_contact_x")], q[names["q"].index(f"{w}_contact_y")] = x, y
        q[names["q"].index(f"tire_z_{w}")] = dz
    qd = np.zeros(len(names["qd"]))
    for w in ("fl", "fr", "rl", "rr"):
        for j in (f"wheel_{w}_spin_d", f"drive_{w}_d"):
            qd[names["qd"].index(j)] = speed / 0.3
    x, _ = ClosureProjection(model.functions["closure"], model.parameter_defaults)(
        np.concatenate([q, qd])
    )
    return x, np.zeros(len(names["tau"]))


@dataclass
class VehicleRun:
    """One run of the vehicle benchmark: costs of making the code, and ode timings (ns)."""

    split_above: int
    dof: dict[str, int]
    n_x: int
    generation_s: float
    generation_mib: float
    compile_s: dict[str, float]
    c_bytes: int
    ops: dict[str, int]
    rows: list[tuple[str, float]] = field(default_factory=list)
    """(implementation, median ns of one ode evaluation); the first is the reference."""


def measure(split_above: int = 0, numeric: bool = True) -> VehicleRun:
    """Generate, compile and time the vehicle's ode (``split_above``: see soagen.codegen.split)."""
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        gen_s, gen_mib = generation_cost(TOPOLOGY, tmp / "gen", split_above)
        folder = tmp / "model"
        generate(TOPOLOGY, folder, split_above=split_above)
        model = load_model(folder)
        stem, F, p = model.info["name"], model.functions, model.parameter_defaults
        _, o1 = compile_object(folder, stem, "-O1")
        obj, o2 = compile_object(folder, stem, "-O2")
        native, o3 = compile_object(folder, stem, "-O3 -march=native")
        x, u = rolling_state(model, load_topology(TOPOLOGY), 10.0)
        ode = F["ode"]
        at = [x, u, p]
        c_ns = c_loop_ns(folder, stem, ode, ["-O2"], repeats=2000, model_object=obj, values=at)
        c_native = c_loop_ns(folder, stem, ode, ["-O3", "-march=native"], repeats=2000,
                             model_object=native, values=at)  # fmt: skip
        lib = folder / "libfast.so"
        batch = folder / "batch.c"
        batch.write_text(render_template("c_runtime/batch.c.j2"), encoding="utf-8")
        subprocess.run(["gcc", "-O2", "-fPIC", "-shared", str(obj), str(batch), "-o", str(lib),
                        "-lm"], check=True)  # fmt: skip
        fast = FastFunction(lib, ode)
        for buffer, value in zip(fast.inputs, (x, u, p), strict=True):
            buffer[: len(value)] = value
        fast.call()
        assert np.allclose(fast.outputs[0][: len(x)], np.asarray(ode(x, u, p)).ravel(),
                           rtol=1e-9, atol=1e-9)  # fmt: skip
        run = VehicleRun(
            split_above,
            model.info["dof"],
            len(x),
            gen_s,
            gen_mib,
            {"-O1": o1, "-O2": o2, "-O3 -march=native": o3},
            (folder / f"{stem}.c").stat().st_size,
            {k: operation_count(F[k]) for k in ("fd", "ode")},
        )
        n_batch = 1000
        X = np.tile(x, (n_batch, 1))
        batch_ns = python_ns(lambda: fast.batch(X, u, np.asarray(p)), 1, batches=5) / n_batch
        external = ca.external(ode.name(), str(lib))
        mapped, Xm = ode.map(100), np.tile(x[:, None], (1, 100))
        run.rows = [
            ("generated C, C loop, gcc -O2", c_ns),
            ("generated C, C loop, gcc -O3 -march=native", c_native),
            ("generated C from Python (FastFunction.call)", python_ns(fast.call, 2000)),
            ("generated C batched, per state (FastFunction.batch)", batch_ns),
            ("generated C via casadi.external, from Python",
             python_ns(lambda: external(x, u, p), 200)),
            ("CasADi virtual machine, single call (numpy in)",
             python_ns(lambda: ode(x, u, p), 200)),
            ("CasADi virtual machine, map(100), per state",
             python_ns(lambda: mapped(Xm, u, p), 3, batches=5) / 100),
        ]  # fmt: skip
        if numeric:
            topology = load_topology(TOPOLOGY)
            closed = ClosedChainNumeric(topology)
            n = len(model.info["names"]["q"])

            def kkt() -> object:
                qdd = closed.forward_dynamics(x[:n], x[n:], u)
                return qdd, closed.tree.contact_rates(x[:n], x[n:])

            run.rows.append(("numerical solution (numpy KKT)", python_ns(kkt, 5, batches=5)))
        return run


def report(run: VehicleRun) -> str:
    """The run as text: DOF, costs, and the ode table in Markdown."""
    d, c_ns = run.dof, run.rows[0][1]
    lines = [
        f"four_wheel_vehicle{f' (split above {run.split_above})' if run.split_above else ''}: "
        f"{d['joints']} joint DOF + {d['pseudo']} pseudo, {d['independent']} independent; "
        f"state x has {run.n_x} entries",
        f"  generation {run.generation_s:.2f} s, peak {run.generation_mib:.0f} MiB; C "
        f"({run.c_bytes / 1e6:.1f} MB) compile "
        + ", ".join(f"{k} {v:.1f} s" for k, v in run.compile_s.items())
        + f"; ops fd {run.ops['fd']}, ode {run.ops['ode']}",
        "| ode(x, u, p), one evaluation | median | ratio to generated C |",
        "|---|---|---|",
    ]
    lines += [f"| {label} | {ns / 1000:.2f} us | {ns / c_ns:.2f}x |" for label, ns in run.rows]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split-above", type=int, default=0, help="see soagen generate")
    print(report(measure(parser.parse_args().split_above)))


if __name__ == "__main__":
    main()
