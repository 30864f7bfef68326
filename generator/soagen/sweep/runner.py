"""Run a study's cases: serially in this process, or in batches on Dask (``distributed``).

``workers == 1`` without a scheduler: no Dask at all, the cases one by one here. Else a
``distributed.LocalCluster`` of ``workers`` processes with one thread each, or the cluster
at ``scheduler`` (``tcp://HOST:PORT``). The model bundle and the job are scattered once
(broadcast); each task is :func:`soagen.sweep.worker.run_batch` on a batch of cases. The
same function computes every row wherever it runs, on the same compiled library, so the
rows do not depend on where they ran (tests/sweep/test_runner.py).

Ctrl-C (SIGINT) while cases run only sets a flag: the loop stops taking results, cancels
what is pending, closes the cluster and returns with ``interrupted`` set; the finished
cases are already in the journal.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from typing import Any

from soagen.sweep.case_run import Outcome, refused
from soagen.sweep.worker import Job, ModelBundle, Task, run_batch


class SchedulerError(ValueError):
    """The Dask scheduler cannot be reached, or Dask is not installed: one line with the fix."""


def require_dask() -> None:
    """Raise :class:`SchedulerError` if ``distributed`` is not installed."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise SchedulerError(
            'Dask is not installed (pip install -e ".[sweep]", or give --workers 1 to run serially)'
        ) from None


QUIET_WORKERS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "5s",
}
"""Dask settings of the LocalCluster's workers: no statistical profiler, slow housekeeping.

A case is pure Python holding the GIL; every wake-up of a worker's event loop (its 20 ms
tick by default) takes the GIL from it, and on a loaded machine waits for the OS to run
that thread. 12 cart cases, load average 15 on 2 cores: serial 8.8 s, 1 Dask worker
13.8 s with Dask's defaults, 10.7 s with these."""

TASKS_PER_WORKER = 16
"""Default batching: about this many tasks per worker (load balance, progress, overhead)."""


@dataclass
class RunStats:
    """What a run of cases measured: wall time, cases, their compute time, the batching."""

    workers: int
    batch: int
    wall: float = 0.0
    """s from the first submission to the last result (worker start-up excluded)."""
    start_up: float = 0.0
    """s to start the cluster and send the model."""
    cases: int = 0
    compute: float = 0.0
    """s spent inside the cases (sum over the workers)."""
    interrupted: bool = False
    lost: list[str] = field(default_factory=list)
    """Reasons of batches whose worker failed (their cases are failed rows)."""

    @property
    def rate(self) -> float:
        """Cases per second of wall time."""
        return self.cases / self.wall if self.wall > 0 else math.nan

    @property
    def overhead(self) -> float:
        """The share of the workers' time not spent in cases (dispatch, loading, idle tail)."""
        capacity = self.workers * self.wall
        return 1.0 - self.compute / capacity if capacity > 0 else math.nan


class Progress:
    """One stderr line every ``every`` s: cases done / total, rate, ETA, failures."""

    def __init__(self, total: int, done: int = 0, every: float = 5.0, quiet: bool = False) -> None:
        self.total, self.done, self.start_done = total, done, done
        self.every, self.quiet, self.failed = every, quiet, 0
        self.start = self.last = time.perf_counter()

    def update(self, outcomes: Sequence[Outcome], force: bool = False) -> None:
        self.done += len(outcomes)
        self.failed += sum(o.row["status"] == "failed" for o in outcomes)
        now = time.perf_counter()
        if self.quiet or (now - self.last < self.every and not force):
            return
        self.last = now
        print(self.line(now), file=sys.stderr, flush=True)

    def line(self, now: float) -> str:
        ran = self.done - self.start_done
        rate = ran / (now - self.start) if now > self.start else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        shown = (
            "?"
            if not math.isfinite(eta)
            else (f"{eta:.0f} s" if eta < 120 else f"{eta / 60:.1f} min")
        )
        return (
            f"sweep: {self.done} / {self.total} cases ({100 * self.done / self.total:.0f} %), "
            f"{rate:.3g} cases/s, ETA {shown}, {self.failed} failed (Ctrl-C stops; "
            "--resume continues)"
        )


@contextmanager
def sigint_flag() -> Iterator[threading.Event]:
    """SIGINT sets the returned event instead of raising (main thread only), meanwhile."""
    flag = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    previous = signal.signal(signal.SIGINT, lambda _s, _f: flag.set())
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


def batches(tasks: Sequence[Task], size: int) -> list[list[Task]]:
    """``tasks`` cut into consecutive batches of ``size`` (the last may be shorter)."""
    return [list(tasks[k : k + size]) for k in range(0, len(tasks), size)]


def batch_size(n_tasks: int, workers: int, requested: int | None) -> int:
    """The cases per task: ``requested``, else about TASKS_PER_WORKER tasks per worker."""
    if requested:
        return requested
    return max(1, math.ceil(n_tasks / (TASKS_PER_WORKER * workers)))


def run_serial(
    bundle: ModelBundle,
    job: Job,
    tasks: Sequence[Task],
    on_outcomes: Callable[[list[Outcome]], None],
) -> RunStats:
    """The cases one by one in this process (no Dask). Ctrl-C stops after the current case.

    The runtime's integrator takes SIGINT while a case runs (that case is dropped: it did
    not finish); between cases the flag does.
    """
    stats = RunStats(workers=1, batch=1)
    start = time.perf_counter()
    with sigint_flag() as flag:
        for task in tasks:
            if flag.is_set():
                stats.interrupted = True
                break
            try:
                outcomes = run_batch(bundle, job, [task])
            except KeyboardInterrupt:
                stats.interrupted = True
                break
            stats.cases += 1
            stats.compute += outcomes[0].seconds
            on_outcomes(outcomes)
    stats.wall = time.perf_counter() - start
    return stats


def _failed_batch(job: Job, batch: list[Task], reason: str) -> list[Outcome]:
    """Rows for a batch whose worker died or raised: every case failed with the reason.

    They are not final: the journal leaves them out, so ``--resume`` runs them again.
    """
    rows = [refused(t.case, list(job.variables), job.metrics, reason) for t in batch]
    return [replace(o, final=False) for o in rows]


def _local_cluster(workers: int) -> Any:
    """A LocalCluster of ``workers`` processes, one thread each, that ignore SIGINT.

    The worker processes are started with SIGINT ignored (inherited across their exec; a
    terminal's Ctrl-C reaches the whole process group): the sweep's process alone handles
    it and closes the cluster, instead of each worker dying with a traceback.
    """
    import logging

    import dask
    from distributed import LocalCluster

    previous = signal.getsignal(signal.SIGINT)
    main = threading.current_thread() is threading.main_thread()
    if main:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with dask.config.set(QUIET_WORKERS):
            return LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",
                silence_logs=logging.CRITICAL,
            )
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)


def run_dask(
    bundle: ModelBundle,
    job: Job,
    tasks: Sequence[Task],
    on_outcomes: Callable[[list[Outcome]], None],
    workers: int,
    scheduler: str | None = None,
    batch: int | None = None,
) -> RunStats:
    """The cases in batches on a LocalCluster of ``workers`` processes, or at ``scheduler``."""
    from distributed import Client

    start = time.perf_counter()
    cluster: Any = None
    with sigint_flag() as flag:
        if scheduler is None:
            cluster = _local_cluster(workers)
        try:
            client = Client(cluster if cluster is not None else scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            if cluster is not None:
                cluster.close()
            raise SchedulerError(
                f"cannot reach the Dask scheduler at {scheduler}: {exc} "
                "(check the address, e.g. tcp://HOST:8786, and that it runs)"
            ) from None
        try:
            if scheduler is not None:
                workers = max(1, len(client.scheduler_info()["workers"]))
            size = batch_size(len(tasks), workers, batch)
            stats = RunStats(workers=workers, batch=size)
            [bundle_f, job_f] = client.scatter([bundle, job], broadcast=True)
            stats.start_up = time.perf_counter() - start
            chunks = batches(tasks, size)
            t0 = time.perf_counter()
            pending = {
                client.submit(run_batch, bundle_f, job_f, chunk, pure=False): chunk
                for chunk in chunks
            }
            while pending and not flag.is_set():
                done = [f for f in pending if f.done()]
                if not done:
                    time.sleep(0.05)
                    continue
                for future in done:
                    chunk = pending.pop(future)
                    try:
                        outcomes = future.result()
                    except Exception as exc:  # a worker died, or the task raised
                        reason = f"the worker running this case failed: {type(exc).__name__}: {exc}"
                        stats.lost.append(reason)
                        outcomes = _failed_batch(job, chunk, reason)
                    stats.cases += len(outcomes)
                    stats.compute += sum(o.seconds for o in outcomes)
                    on_outcomes(outcomes)
            stats.wall = time.perf_counter() - t0
            if pending:
                stats.interrupted = True
                client.cancel(list(pending))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    return stats
