"""The wishbone vehicle against the paper's in one run: generation, gcc -O2, ode in C.

    python3 benchmarks/vehicle_wishbone.py      # about 10 minutes (gcc on 20 MB of C)

For examples/four_wheel_vehicle.yaml (the paper's) and
examples/vehicle/four_wheel_vehicle_wishbone.yaml (slip tires, double wishbones, rack):
``soagen generate`` wall time and peak memory (a fresh process), the size of the C, gcc
-O2 compile time, and one evaluation of x_dot = ode(x, u, p) in a C loop (gcc -O2) at a
consistent state rolling straight at 10 m/s. Medians; the ratio is to the paper's
vehicle of the same run.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import ROOT, c_loop_ns, compile_object, generation_cost

from soagen.pipeline import generate
from soagen.runtime.integrate import ClosureProjection
from soagen.runtime.model import GeneratedModel, load_model

TOPOLOGIES = (
    ROOT / "examples" / "four_wheel_vehicle.yaml",
    ROOT / "examples" / "vehicle" / "four_wheel_vehicle_wishbone.yaml",
)
CORNERS = {"fl": (1.1, 0.75, -0.0189), "fr": (1.1, -0.75, -0.0189),
           "rl": (-1.5, 0.75, -0.0144), "rr": (-1.5, -0.75, -0.0144)}  # fmt: skip
"""Contact (x, y) and static tire deflection (m) of each corner (both vehicles)."""


def rolling_state(model: GeneratedModel, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """A consistent state on its tires, rolling straight at ``speed`` (m/s)."""
    names = model.info["names"]
    q = np.zeros(len(names["q"]))
    for w, (x, y, dz) in CORNERS.items():
        q[names["q"].index(f"{w}_contact_x")], q[names["q"].index(f"{w}_contact_y")] = x, y
        q[names["q"].index(f"tire_z_{w}")] = dz
    qd = np.zeros(len(names["qd"]))
    for w in CORNERS:
        for j in (f"wheel_{w}_spin_d", f"drive_{w}_d"):
            qd[names["qd"].index(j)] = speed / 0.3
    x, _ = ClosureProjection(model.functions["closure"], model.parameter_defaults)(
        np.concatenate([q, qd])
    )
    return x, np.zeros(len(names["tau"]))


def measure(topology: Path, tmp: Path) -> dict[str, float]:
    """Generation (s, MiB), C size (MB), gcc -O2 (s) and ode in a C loop (us) of one vehicle."""
    gen_s, gen_mib = generation_cost(topology, tmp / "gen")
    folder = tmp / "model"
    generate(topology, folder)
    model = load_model(folder)
    stem, p = model.info["name"], model.parameter_defaults
    obj, o2 = compile_object(folder, stem, "-O2")
    x, u = rolling_state(model, 10.0)
    ns = c_loop_ns(folder, stem, model.functions["ode"], ["-O2"], repeats=200,
                   model_object=obj, values=[x, u, p])  # fmt: skip
    c_mb = (folder / f"{stem}.c").stat().st_size / 1e6
    return {"generate_s": gen_s, "generate_MiB": gen_mib, "C_MB": c_mb, "gcc_O2_s": o2,
            "ode_us": ns / 1e3, "n_x": float(len(x))}  # fmt: skip


def main() -> None:
    rows = []
    for topology in TOPOLOGIES:
        with tempfile.TemporaryDirectory() as tmp_name:
            rows.append((topology.stem, measure(topology, Path(tmp_name))))
            print(topology.stem, rows[-1][1], flush=True)
    base = rows[0][1]["ode_us"]
    print("| vehicle | states | generate (s) | peak MiB | C (MB) | gcc -O2 (s) | ode, C (us) "
          "| ratio |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for name, r in rows:
        print(f"| {name} | {r['n_x']:.0f} | {r['generate_s']:.1f} | {r['generate_MiB']:.0f} | "
              f"{r['C_MB']:.1f} | {r['gcc_O2_s']:.1f} | {r['ode_us']:.1f} | "
              f"{r['ode_us'] / base:.2f} |")  # fmt: skip


if __name__ == "__main__":
    main()
