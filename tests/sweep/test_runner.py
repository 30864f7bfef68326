"""The sweep end to end: serial == 2 Dask workers bit for bit, failing cases as rows, resume.

Small studies on the committed cart and double pendulum (0.05-0.1 s of model time per
case). The equality is of the files themselves: results.csv (every number written
round-trip exact) and a trajectory, from a serial run (no Dask) and from a LocalCluster
of 2 processes in batches of 2.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from soagen.sweep import command
from soagen.sweep.command import SweepArguments, run_sweep
from soagen.sweep.results import read_journal, read_results
from tests.conftest import EXAMPLES, ROOT

CART = str(EXAMPLES / "two_wheeled_cart.yaml")
CART_A = str(EXAMPLES / "scenarios" / "two_wheeled_cart_A.yaml")

CART_STUDY = """\
variables:
  left: {values: [0.0, 0.5, 1.0]}
  right: {values: [0.2, 0.4]}
set:
  duration: 0.1
  inputs:
    tau_hub_left: "left / (left - 0.5)"     # no value at left = 0.5: those cases end early
    tau_hub_right: right
metrics:
  heading: {final: load0_yaw}
  max_pitch: {max_abs: load0_pitch}
  min_normal: {min: [left_normal, right_normal]}
  drop: {first_below: load0_z, value: 0.4}
trajectories: [5]
batch: 2
"""


def write(tmp_path: Path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return str(path)


def sweep(tmp_path: Path, generate, study: str, out: str, **options) -> int:
    arguments = SweepArguments(CART, CART_A, study, str(tmp_path / out), quiet=True, **options)
    return run_sweep(arguments, generate)


def test_serial_and_two_dask_workers_give_the_same_bytes(tmp_path: Path, generate) -> None:
    study = write(tmp_path, "cart_study.yaml", CART_STUDY)
    assert sweep(tmp_path, generate, study, "serial", workers=1) == 0
    assert sweep(tmp_path, generate, study, "dask", workers=2) == 0
    serial, dask = tmp_path / "serial", tmp_path / "dask"
    for name in ("results.csv", "cart_study_case_00005.csv"):
        assert (serial / name).read_bytes() == (dask / name).read_bytes(), name
    rows = read_results(serial / "results.csv")
    assert [r["status"] for r in rows] == ["complete", "complete", "incomplete", "incomplete",
                                           "complete", "complete"]  # fmt: skip
    assert "left / (left - 0.5)" in rows[2]["error"] and "cannot be computed" in rows[2]["error"]
    assert rows[2]["error"].startswith(f"{study}:7: set.inputs.tau_hub_left")
    assert all(float(r["end_time"]) == 0.1 for r in rows if r["status"] == "complete")
    assert "LocalCluster of 2 processes, batches of 2" in (dask / "summary.md").read_text()
    assert "serial (no Dask), batches of 1" in (serial / "summary.md").read_text()


def test_a_cluster_by_address_gets_the_model_as_bytes(tmp_path: Path, generate) -> None:
    """``--scheduler ADDRESS``: the model travels packed (bytes), the rows are the serial ones."""
    import logging

    from distributed import LocalCluster

    study = write(tmp_path, "cart_study.yaml", CART_STUDY.replace("[0.0, 0.5, 1.0]", "[0.0]"))
    assert sweep(tmp_path, generate, study, "serial", workers=1) == 0
    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=":0",
                      silence_logs=logging.CRITICAL) as cluster:  # fmt: skip
        assert sweep(tmp_path, generate, study, "remote", scheduler=cluster.scheduler_address) == 0
    remote = tmp_path / "remote"
    assert (remote / "results.csv").read_bytes() == (
        tmp_path / "serial" / "results.csv"
    ).read_bytes()
    assert cluster.scheduler_address in (remote / "summary.md").read_text()


def test_a_metric_is_the_trajectory_reduced(tmp_path: Path, generate) -> None:
    """The row's metrics against the trajectory CSV the same case wrote (numpy on the file)."""
    import numpy as np

    study = write(tmp_path, "cart_study.yaml", CART_STUDY)
    assert sweep(tmp_path, generate, study, "out", workers=1) == 0
    row = read_results(tmp_path / "out" / "results.csv")[5]
    table = np.genfromtxt(tmp_path / "out" / "cart_study_case_00005.csv", delimiter=",",
                          names=True)  # fmt: skip
    assert float(row["heading"]) == table["load0_yaw"][-1]
    assert float(row["max_pitch"]) == np.abs(table["load0_pitch"]).max()
    assert float(row["min_normal"]) == min(table["left_normal"].min(), table["right_normal"].min())
    assert float(row["max_pitch"]) > 0.09  # released pitched 0.1 rad: a real value, not a default


PENDULUM_SCENARIO = "duration: 0.05\ninitial: {q: {upper: 0.3}}\n"
PENDULUM_STUDY = """\
variables:
  m: {values: [1.2, 0.8, -1.0]}
  r: {values: [1.0e-9, 1.0e-20]}
set:
  rtol: r
  parameters: {m2: m}
  inputs: {tau_upper: "1 / (m - 0.8)"}
metrics:
  swing: {max_abs: upper}
"""


def test_failing_cases_are_rows_with_their_error(tmp_path: Path, generate) -> None:
    scenario = write(tmp_path, "swing.yaml", PENDULUM_SCENARIO)
    study = write(tmp_path, "pendulum.yaml", PENDULUM_STUDY)
    arguments = SweepArguments(str(EXAMPLES / "double_pendulum.yaml"), scenario, study,
                               str(tmp_path / "out"), workers=1, quiet=True)  # fmt: skip
    assert run_sweep(arguments, generate) == 0
    rows = read_results(tmp_path / "out" / "results.csv")
    assert [r["status"] for r in rows] == ["complete", "failed", "incomplete", "failed",
                                           "failed", "failed"]  # fmt: skip
    assert float(rows[0]["swing"]) >= 0.3 and rows[0]["error"] == ""
    assert "set.rtol: 1e-20 is outside [1e-13, 0.01]" in rows[1]["error"]
    assert "cannot be computed at t = 0 s" in rows[2]["error"]
    assert "refuses the parameters m2 = -1: negative mass -1 kg" in rows[4]["error"]
    assert all(r["swing"] == "nan" for r in rows[1::2] if r["status"] == "failed")
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert "| failed | 4 |" in summary and "First errors (of 5)" in summary


def test_an_interrupted_sweep_resumes_without_redoing_cases(
    tmp_path: Path, generate, monkeypatch: pytest.MonkeyPatch
) -> None:
    study = write(tmp_path, "cart_study.yaml", CART_STUDY)
    assert sweep(tmp_path, generate, study, "full", workers=1) == 0
    appended = []
    real_append = command.append_journal

    def append_then_ctrl_c(out: Path, rows: list) -> None:
        real_append(out, rows)
        appended.append(len(rows))
        if len(appended) == 2:
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C after the second case

    monkeypatch.setattr(command, "append_journal", append_then_ctrl_c)
    assert sweep(tmp_path, generate, study, "part", workers=1) == 130
    part = tmp_path / "part"
    assert len(read_results(part / "results.csv")) == 2  # what finished is kept
    with open(part / "journal.jsonl", "a") as fh:
        fh.write('{"key": "torn line of a killed run')  # a killed process's last line
    monkeypatch.setattr(command, "append_journal", real_append)
    assert sweep(tmp_path, generate, study, "part", workers=1, resume=True) == 0
    assert (part / "results.csv").read_bytes() == (tmp_path / "full" / "results.csv").read_bytes()
    lines = (part / "journal.jsonl").read_text().splitlines()
    assert len(lines) == 2 + 1 + 4  # 2 before the interrupt, the torn line, 4 run on resume
    assert len(read_journal(part)) == 6
    # resuming a finished sweep runs nothing and leaves the same table
    assert sweep(tmp_path, generate, study, "part", workers=1, resume=True) == 0
    assert len((part / "journal.jsonl").read_text().splitlines()) == 7


def run_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "generator")}
    return subprocess.run([sys.executable, "-m", "soagen.cli", "sweep", *args], cwd=cwd,
                          env=env, capture_output=True, text=True, timeout=900)  # fmt: skip


def test_the_command_end_to_end(tmp_path: Path) -> None:
    """``soagen sweep`` itself: real generation, a 2-case study, serial; then the refusals."""
    study = write(tmp_path, "tiny.yaml", CART_STUDY.replace("[0.0, 0.5, 1.0]", "[0.0, 1.0]"))
    out = tmp_path / "out"
    done = run_cli(CART, "--scenario", CART_A, "--study", study, "--out", str(out),
                   "--workers", "1", cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "wrote" in done.stdout and "4 cases, 0 failed" in done.stdout
    assert "sweep: 4 cases, 0 already done, 4 to run serially" in done.stderr
    assert sorted(p.name for p in out.iterdir()) == [
        "journal.jsonl", "results.csv", "summary.md", "sweep.json", "tiny_heading.png",
    ]  # fmt: skip
    again = run_cli(CART, "--scenario", CART_A, "--study", study, "--out", str(out), cwd=tmp_path)
    assert again.returncode == 2 and "give --force to replace it" in again.stderr
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("mine")
    refused = run_cli(CART, "--scenario", CART_A, "--study", study, "--out",
                      str(tmp_path / "mine"), cwd=tmp_path)  # fmt: skip
    assert refused.returncode == 2 and (tmp_path / "mine" / "notes.txt").read_text() == "mine"
    bad = write(tmp_path, "bad.yaml", CART_STUDY.replace("max_abs:", "maxabs:"))
    wrong = run_cli(CART, "--scenario", CART_A, "--study", bad, "--out", str(tmp_path / "b"),
                    cwd=tmp_path)  # fmt: skip
    assert wrong.returncode == 2 and not (tmp_path / "b").exists()
    assert wrong.stderr.count("\n") == 1 and f"{bad}:11: metrics.max_pitch" in wrong.stderr


DYING_LIBRARY = """\
#include <unistd.h>
__attribute__((constructor)) static void die_when_loaded(void) { _exit(7); }
"""


def test_a_worker_that_dies_fails_its_cases_and_leaves_them_for_a_resume(tmp_path: Path) -> None:
    """A worker process that dies (its model library ends the process when loaded).

    Dask gives up on the batch (KilledWorker, no retries allowed here), so every case of
    it is a failed row naming the worker, not final: the journal leaves such rows out and
    ``--resume`` runs them again. The sweep itself goes on to the end.
    """
    import dask

    from soagen.sweep.cases import make_cases
    from soagen.sweep.runner import run_dask
    from soagen.sweep.study import read_study
    from soagen.sweep.worker import Job, ModelBundle, Task

    source = tmp_path / "dies.c"
    source.write_text(DYING_LIBRARY, encoding="utf-8")
    library = tmp_path / "libdies.so"
    subprocess.run(["gcc", "-shared", "-fPIC", str(source), "-o", str(library)], check=True)
    study = read_study(write(tmp_path, "cart_study.yaml", CART_STUDY))
    cases = make_cases(study, "cart_study")
    job = Job(CART_A, Path(CART_A).read_text(encoding="utf-8"), study.settings, study.metrics,
              tuple(v.name for v in study.variables))  # fmt: skip
    model = ROOT / "generated" / "two_wheeled_cart"
    bundle = ModelBundle("dies-when-loaded", str(model), str(library))
    got: list = []
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        stats = run_dask(bundle, job, [Task(c) for c in cases], got.extend, workers=1, batch=3)
    assert len(got) == len(cases) == 6 and not stats.interrupted
    assert len(stats.lost) == 2  # both batches of 3
    assert all(not o.final for o in got)
    assert all(o.row["status"] == "failed" for o in got)
    assert all("the worker running this case failed: KilledWorker" in o.row["error"] for o in got)
