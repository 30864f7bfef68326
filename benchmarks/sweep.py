"""Sweep throughput: cases per second against a plain loop, and 1 -> 2 Dask workers.

    python3 benchmarks/sweep.py [--cases 24] [--duration 0.5]   # about 2 minutes

One run, one study (the cart of scenario A under constant wheel torques, a grid of
``--cases`` cases of ``--duration`` s, the metrics of examples/studies/
two_wheeled_cart_torques.yaml), four ways:

* **plain loop**: what a user writes by hand over ``soagen simulate``'s runtime in one
  process: the model loaded with soagen.runtime.model.load_model (CasADi's virtual
  machine), each case's scenario, soagen.runtime.scenario.run, the trajectory's columns and
  the metrics; the reference of every ratio;
* **sweep serial** (``--workers 1``): soagen.sweep.runner.run_serial, the compiled C;
* **sweep Dask, 1 worker** and **2 workers**: soagen.sweep.runner.run_dask on a
  LocalCluster, the default batching; wall time from the first submission (the cluster's
  start-up reported apart).

Also the Dask round trip of an empty task (per-task overhead) against the work of one
batch: the batching keeps it below 5 %. The machine is shared: the load average is printed
with the numbers.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "generator"))

from soagen.runtime.model import load_model  # noqa: E402
from soagen.runtime.outputs import trajectory_table  # noqa: E402
from soagen.runtime.scenario import run  # noqa: E402
from soagen.runtime.scenario_file import load_scenario  # noqa: E402
from soagen.sweep.case_run import case_scenario, metric_value  # noqa: E402
from soagen.sweep.cases import make_cases  # noqa: E402
from soagen.sweep.command import compiled_library  # noqa: E402
from soagen.sweep.runner import batch_size, run_dask, run_serial  # noqa: E402
from soagen.sweep.study import read_study  # noqa: E402
from soagen.sweep.worker import Job, Task, bundle_model  # noqa: E402

MODEL = ROOT / "generated" / "two_wheeled_cart"
SCENARIO = ROOT / "examples" / "scenarios" / "two_wheeled_cart_A.yaml"


def study_text(cases: int, duration: float) -> str:
    side = max(1, round(cases**0.5))
    return f"""\
variables:
  left: {{from: 0.0, to: 1.0, count: {side}}}
  right: {{from: 0.0, to: 1.0, count: {max(1, cases // side)}}}
set:
  duration: {duration}
  inputs: {{tau_hub_left: left, tau_hub_right: right}}
metrics:
  heading: {{final: load0_yaw}}
  max_pitch: {{max_abs: load0_pitch}}
  distance: {{final: "sqrt(load0_x**2 + load0_y**2)"}}
  min_normal: {{min: [left_normal, right_normal]}}
  final_energy: {{final: E_total}}
"""


def empty_task_seconds(n: int = 200) -> float:
    """Median-free mean round trip of an empty task on a 2-worker LocalCluster (s)."""
    import logging

    from distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, dashboard_address=None, silence_logs=logging.ERROR
        ) as cluster,
        Client(cluster) as client,
    ):
        client.gather(client.map(abs, range(10), pure=False))  # warm up
        start = time.perf_counter()
        client.gather(client.map(abs, range(n), pure=False))
        return 2 * (time.perf_counter() - start) / n  # two workers share the n tasks


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=24)
    ap.add_argument("--duration", type=float, default=0.5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="soagen-bench-sweep-") as tmp:
        path = Path(tmp) / "bench.yaml"
        path.write_text(study_text(args.cases, args.duration), encoding="utf-8")
        study = read_study(path)
        cases = make_cases(study, "benchmark")
        library = compiled_library(MODEL, "two_wheeled_cart", lambda m: None)
        rows: dict[str, float] = {}
        loaded = time.perf_counter()
        model = load_model(MODEL)
        base = load_scenario(SCENARIO, model)
        loaded = time.perf_counter() - loaded
        start = time.perf_counter()
        for case in cases:  # the plain loop
            result = run(model, case_scenario(base, study.settings, case.values), progress=False)
            header, table = trajectory_table(result)
            [metric_value(m, header, table) for m in study.metrics]
        rows["plain loop (runtime, one process)"] = time.perf_counter() - start
        job = Job(
            str(SCENARIO),
            SCENARIO.read_text(encoding="utf-8"),
            study.settings,
            study.metrics,
            tuple(v.name for v in study.variables),
        )
        tasks = [Task(c) for c in cases]
        bundle = bundle_model(MODEL, library, pack=False)
        serial = run_serial(bundle, job, tasks, lambda _o: None)
        rows["sweep serial (--workers 1, no Dask)"] = serial.wall
        dask = {w: run_dask(bundle, job, tasks, lambda _o: None, w) for w in (1, 2)}
        for w, stats in dask.items():
            rows[f"sweep Dask, {w} worker{'s' if w > 1 else ''}"] = stats.wall
        per_task = empty_task_seconds()
    n, reference = len(cases), rows["plain loop (runtime, one process)"]
    print(
        f"{n} cases of {args.duration} s (cart, scenario A); load average "
        f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}; model load {loaded:.2f} s"
    )
    print("\n| way | wall (s) | cases/s | vs plain loop |\n| --- | --- | --- | --- |")
    for name, wall in rows.items():
        print(f"| {name} | {wall:.2f} | {n / wall:.3g} | {reference / wall:.2f}x |")
    d1, d2 = dask[1], dask[2]
    print(
        f"\nscaling 1 -> 2 Dask workers: {d1.wall / d2.wall:.2f}x "
        f"(start-up {d1.start_up:.1f} s / {d2.start_up:.1f} s, not in the walls)"
    )
    size = batch_size(n, 2, None)
    per_case = serial.compute / n
    print(
        f"empty task round trip {1e3 * per_task:.2f} ms; one case {1e3 * per_case:.1f} ms; "
        f"batches of {size} -> per-task overhead {100 * per_task / (size * per_case):.2f} % "
        f"of a batch's work (1 case per task: {100 * per_task / per_case:.2f} %); workers' "
        f"time outside the cases, 2 workers: {100 * d2.overhead:.1f} %"
    )


if __name__ == "__main__":
    main()
