"""The ``soagen`` command: a thin layer over the pipeline. Bad input exits with status 2.

Every failure a user can cause is one line on stderr: bad input exits 2, Ctrl-C 130,
SIGTERM 143 (SIGHUP 129), each after the temporary folders are removed; a closed pipe
(``soagen schema | head``) ends quietly with 141.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from types import FrameType

from soagen import __version__
from soagen.info import closure_summary, info_table
from soagen.model.parse import load_topology
from soagen.model.schema import SCHEMA
from soagen.model.topology import TopologyError
from soagen.model.urdf import add_import_arguments, cmd_import


class Terminated(BaseException):
    """Raised by the SIGTERM/SIGHUP handler, so that cleanup (``finally``) runs."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(signal.Signals(signum).name)


_received: list[int] = []
"""Signals received during this command (CasADi can swallow the exception they raise)."""

GRACE_SECONDS = 0.75
"""After a signal, the time the command has to unwind (its ``finally`` blocks remove its
temporary folders) before a watchdog removes them itself and exits: CasADi's wrappers
can catch the exception a handler raises inside a call and drop it."""

_report_lock = threading.Lock()
_reported: list[str] = []


def _report_once(line: str) -> None:
    """Print the command's one-line end report, once (main thread or watchdog)."""
    with _report_lock:
        if not _reported:
            _reported.append(line)
            print(line, file=sys.stderr, flush=True)


def _stop_line(command: str, signum: int) -> str:
    if signum == signal.SIGINT:
        return f"soagen {command}: interrupted; nothing half-written left"
    return f"soagen {command}: stopped by {signal.Signals(signum).name}; nothing half-written left"


def _watchdog(command: str, signum: int) -> None:
    from soagen.folders import remove_temporaries
    from soagen.isolate import kill_children

    kill_children()  # first: a child must not write into a folder being removed
    remove_temporaries()
    _report_once(_stop_line(command, signum))
    os._exit(128 + signum)


_timers: list[threading.Timer] = []


def _on_signal(signum: int, _frame: FrameType | None) -> None:
    _received.append(signum)
    if not _timers:
        timer = threading.Timer(GRACE_SECONDS, _watchdog, (_command[0], signum))
        timer.daemon = True
        _timers.append(timer)
        timer.start()
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated(signum)


_command = ["soagen"]


@contextmanager
def _signals_raise(command: str) -> Iterator[None]:
    """SIGINT raises KeyboardInterrupt, SIGTERM and SIGHUP :class:`Terminated`, meanwhile.

    Installed only in the main thread (the only one Python delivers signals to).
    """
    _received.clear()
    _reported.clear()
    _command[0] = command
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    names = [n for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n)]
    previous = {n: signal.signal(getattr(signal, n), _on_signal) for n in names}
    try:
        yield
    finally:
        for n, handler in previous.items():
            signal.signal(getattr(signal, n), handler)


def _cancel_watchdog() -> None:
    while _timers:
        _timers.pop().cancel()


def _checkpoint() -> None:
    """Raise again a signal's exception that a CasADi call caught and dropped."""
    if _received:
        if _received[0] == signal.SIGINT:
            raise KeyboardInterrupt
        raise Terminated(_received[0])


def _progress(start: float | None) -> Callable[[str], None]:
    """A progress reporter: timed lines on stderr (none for ``None``), and a checkpoint.

    A signal dropped inside a CasADi call stops the command at the next stage.
    """

    def say(message: str) -> None:
        _checkpoint()
        if start is not None:
            print(f"[{time.perf_counter() - start:7.2f} s] {message}", file=sys.stderr, flush=True)

    return say


def _generate_silently(topology: str | Path, folder: Path) -> None:
    """The model of ``topology`` into ``folder``, in a child process, without progress lines.

    For the commands that generate a model on the way (simulate, view, sweep); the signal
    checkpoints of :func:`_progress` still stop them.
    """
    from soagen.pipeline import generate

    generate(topology, folder, progress=_progress(None), isolated=True)


def cmd_generate(args: argparse.Namespace) -> int:
    from soagen.pipeline import generate  # heavy imports only when generating

    out = Path(args.out) if args.out else None
    start = time.perf_counter()
    say = _progress(None if args.quiet else start)
    if out is None:
        out = Path("generated") / load_topology(args.topology).name
    generate(
        args.topology,
        out,
        backend=args.backend,
        progress=say,
        target=args.target,
        split_above=args.split_above,
        force=args.force,
        mpc_step=args.mpc_step,
        isolated=True,
    )
    info = json.loads((out.resolve() / "model.json").read_text(encoding="utf-8"))
    dof = info["dof"]
    print(
        f"wrote {out}/ ({info['name']}: {dof['joints']} joint DOF, {dof['independent']} "
        f"independent, {dof['pseudo']} pseudo) in {time.perf_counter() - start:.1f} s"
    )
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    topology = load_topology(args.topology)
    print(info_table(topology))
    if topology.closed:
        print()
        print(closure_summary(topology))
    return 0


def _validate_argument_error(args: argparse.Namespace) -> str | None:
    """The first of validate's --states, --duration, --tol out of range (one line), or None."""
    if args.states < 1:
        return f"--states {args.states}: give at least 1 random state"
    if not (math.isfinite(args.duration) and args.duration >= 0):
        return f"--duration {args.duration:g}: give a finite trajectory length >= 0 s"
    if not (math.isfinite(args.tol) and args.tol > 0):
        return f"--tol {args.tol:g}: give a finite tolerance > 0"
    return None


def cmd_validate(args: argparse.Namespace) -> int:
    from soagen.pipeline import build_checked
    from soagen.validate import validate

    problem = _validate_argument_error(args)
    if problem:
        print(f"soagen validate: {problem}", file=sys.stderr)
        return 2
    topology = load_topology(args.topology)
    built = build_checked(topology)
    result = validate(topology, built, states=args.states, duration=args.duration)
    reference = (
        "soagen.reference.numeric_closure (KKT)" if topology.loads else "soagen.reference.numeric"
    )
    print(
        f"{topology.name}: generated model vs {reference}, {args.states} random consistent "
        f"states and a {args.duration} s trajectory"
    )
    print(result.table(args.tol))
    worst, failed = result.worst(), result.failed(args.tol)
    print(f"largest relative difference {worst:.2e}: {'FAIL' if failed else 'PASS'}")
    return 1 if failed else 0


def cmd_simulate(args: argparse.Namespace) -> int:
    """Generate into a temporary folder, run the scenario, swap the run folder into place.

    The output folder is checked before any work (a user's folder is never written); an
    early end writes what was computed (CSV marked incomplete) and exits 1 with its reason,
    Ctrl-C does the same with exit 130.
    """
    import tempfile

    from soagen.folders import (
        RUN_FOLDER,
        check_output_dir,
        replace_dir_atomically,
        temporary_folder,
    )
    from soagen.runtime.model import load_model
    from soagen.runtime.outputs import describe, write_outputs
    from soagen.runtime.scenario import run
    from soagen.runtime.scenario_file import ScenarioError, load_scenario

    out = check_output_dir(Path(args.out), args.force, RUN_FOLDER)
    with (
        tempfile.TemporaryDirectory(prefix="soagen-simulate-") as tmp,
        temporary_folder(Path(tmp)),
    ):
        _generate_silently(args.topology, Path(tmp) / "model")
        model = load_model(Path(tmp) / "model")
        try:
            scenario = load_scenario(args.scenario, model, load_topology(args.topology))
        except ScenarioError as exc:
            print(f"soagen: {exc}", file=sys.stderr)
            return 2
        result = run(model, scenario)
        written: dict[str, Path | None] = {}

        def fill(folder: Path) -> None:
            csv_path, png = write_outputs(result, folder, False, args.topology)
            written["csv"] = out / csv_path.name
            written["png"] = out / png.name if png else None
            if args.animate and not result.interrupted:  # after Ctrl-C: the CSV, at once
                from soagen.view import AnimationError, write_animation

                topology = load_topology(args.topology)
                try:
                    page = write_animation(folder, topology, scenario.parameters, scenario.plots)
                except AnimationError as exc:  # the run is written all the same
                    print(f"soagen: no animation: {exc}", file=sys.stderr)
                else:
                    written["html"] = out / page.name

        replace_dir_atomically(out, fill, args.force, RUN_FOLDER)
        print(describe(result, written))
    if result.interrupted:
        print(f"soagen: interrupted: wrote {out} up to there (marked incomplete)", file=sys.stderr)
        return 130
    if result.incomplete:
        print(f"soagen: the run ended early: {result.incomplete}", file=sys.stderr)
        return 1
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    """Write RUN_DIR/animation.html from a run folder and the topology it was made from.

    The scenario gives the parameter values and plot panels; it is checked against the
    model (``--model``, else one generated into a temporary folder). A previous
    animation.html is replaced only with ``--force``.
    """
    import tempfile

    from soagen.folders import temporary_folder
    from soagen.runtime.model import load_model
    from soagen.runtime.scenario_file import ScenarioError, load_scenario
    from soagen.view import AnimationError, write_animation
    from soagen.view.page import check_run, run_sources

    run_dir = Path(args.run_dir)
    page = run_dir / "animation.html"
    try:
        args.topology, args.scenario = run_sources(run_dir, args.topology, args.scenario)
        topology = load_topology(args.topology)
        made_by = check_run(run_dir, topology)["scenario"]
        if Path(args.scenario).name != made_by:
            raise AnimationError(f"{run_dir}: is a run of the scenario {made_by} (give that file)")
        if page.is_symlink() or (page.exists() and not page.is_file()):
            raise AnimationError(f"{page}: is not a file soagen wrote (move it away)")
        if page.exists() and not args.force:
            raise AnimationError(f"{page}: exists (give --force to replace it)")
        with tempfile.TemporaryDirectory(prefix="soagen-view-") as tmp, temporary_folder(Path(tmp)):
            if args.model:
                model = load_model(args.model)
            else:
                _generate_silently(args.topology, Path(tmp) / "model")
                model = load_model(Path(tmp) / "model")
            scenario = load_scenario(args.scenario, model, topology)
        written = write_animation(run_dir, topology, scenario.parameters, scenario.plots)
    except (AnimationError, ScenarioError) as exc:
        print(f"soagen: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {written} ({written.stat().st_size / 1e6:.1f} MB)")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    """A study: the scenario over many cases, serially or on Dask (soagen.sweep, docs/sweeps.md)."""
    from soagen.sweep.command import SweepArguments, run_sweep

    arguments = SweepArguments(args.topology, args.scenario, args.study, args.out, args.workers,
                               args.scheduler, args.resume, args.force, args.quiet)  # fmt: skip
    return run_sweep(arguments, _generate_silently)


def _workers(text: str) -> int:
    """--workers: a whole number >= 1."""
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: give a whole number of workers >= 1")
    return int(text)


def cmd_schema(args: argparse.Namespace) -> int:
    print(json.dumps(SCHEMA, indent=2, sort_keys=True))
    return 0


def _operations(text: str) -> int:
    """--split-above's value: 0, or a piece size of at least 1000 operations."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value != 0 and value < 1000:
        raise argparse.ArgumentTypeError(f"{text!r}: give 0 (never split) or at least 1000")
    return value


def _step_seconds(text: str) -> float:
    """A step in seconds for --mpc-step: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number of seconds: {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"the step must be a positive number of seconds: {text}")
    return value


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="soagen",
        description="Symbolic Spatial Operator Algebra dynamics: topology file -> "
        "CasADi Functions and C code.",
    )
    ap.add_argument("--version", action="version", version=f"soagen {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    g = sub.add_parser("generate", help="generate a model folder from a topology file")
    g.add_argument("topology", help="topology YAML file (see docs/topology.md)")
    g.add_argument("--out", help="output folder (default: generated/<model name>)")
    g.add_argument(
        "--backend",
        choices=("casadi", "sympy"),
        default="casadi",
        help="sympy also writes the simplified equations as LaTeX and text",
    )
    g.add_argument("--quiet", action="store_true", help="no progress messages")
    g.add_argument(
        "--force",
        action="store_true",
        help="replace the previous model in --out (never a folder soagen did not write)",
    )
    g.add_argument(
        "--target",
        choices=("model", "c-runtime"),
        default="model",
        help="c-runtime also writes simulate.c (RK4 + CSV) and a Makefile",
    )
    g.add_argument(
        "--split-above",
        type=_operations,
        default=0,
        metavar="OPS",
        help="write functions of more than OPS operations as C pieces of at most OPS "
        "(the largest models compile up to 2x faster, calls cost 15-50%% more; 0: never)",
    )
    g.add_argument(
        "--mpc-step",
        type=_step_seconds,
        default=None,
        metavar="H",
        help="also write MPC stage functions: one RK4 step of H seconds of ode_ind (ode for "
        "trees) with its exact Jacobians, and the derived outputs' Jacobians (docs/mpc.md)",
    )
    g.set_defaults(run=cmd_generate)
    i = sub.add_parser("info", help="print a table of arms, joints and DOF")
    i.add_argument("topology")
    i.set_defaults(run=cmd_info)
    v = sub.add_parser(
        "validate", help="compare the generated model with an independent numerical solution"
    )
    v.add_argument("topology")
    v.add_argument("--states", type=int, default=20, help="random consistent states")
    v.add_argument("--duration", type=float, default=0.5, help="trajectory length (s)")
    v.add_argument("--tol", type=float, default=1e-8, help="largest relative difference")
    v.set_defaults(run=cmd_validate)
    m = sub.add_parser("simulate", help="integrate a model under a scenario: CSV and PNG")
    m.add_argument("topology")
    m.add_argument("--scenario", required=True, help="scenario YAML (see docs/scenarios.md)")
    m.add_argument("--out", required=True, help="output folder (new, empty, or a previous run)")
    m.add_argument(
        "--force", action="store_true", help="replace a previous run in --out (nothing else)"
    )
    m.add_argument(
        "--animate", action="store_true", help="also write animation.html (docs/animation.md)"
    )
    m.set_defaults(run=cmd_simulate)
    w = sub.add_parser("view", help="write a run folder's animation.html (a 3-D web page)")
    w.add_argument("run_dir", help="a run folder of soagen simulate (its --out)")
    w.add_argument(
        "topology", nargs="?", help="the topology the run was made from (default: run.json's)"
    )
    w.add_argument("--scenario", help="the run's scenario (default: the one run.json names)")
    w.add_argument("--model", help="its model folder (default: generated into a temporary one)")
    w.add_argument("--force", action="store_true", help="replace a previous animation.html")
    w.set_defaults(run=cmd_view)
    w = sub.add_parser("sweep", help="run a scenario over a study's cases (docs/sweeps.md)")
    w.add_argument("topology")
    w.add_argument("--scenario", required=True, help="the base scenario YAML")
    w.add_argument("--study", required=True, help="study YAML: variables, settings, metrics")
    w.add_argument("--out", required=True, help="output folder (new, empty, or a previous sweep)")
    w.add_argument(
        "--workers",
        type=_workers,
        default=None,
        help="local worker processes (default: one per core; 1: serial, no Dask)",
    )
    w.add_argument(
        "--scheduler",
        default=None,
        metavar="tcp://HOST:PORT",
        help="run on this Dask cluster instead of a local one",
    )
    w.add_argument(
        "--resume",
        action="store_true",
        help="continue a previous sweep in --out: finished cases are not run again",
    )
    w.add_argument("--force", action="store_true", help="replace a previous sweep in --out")
    w.add_argument("--quiet", action="store_true", help="no progress messages")
    w.set_defaults(run=cmd_sweep)
    s = sub.add_parser("schema", help="print the JSON Schema of topology files")
    s.set_defaults(run=cmd_schema)
    i = sub.add_parser("import", help="print a URDF chain (root -> tip link) as a topology arm")
    add_import_arguments(i)
    i.set_defaults(run=cmd_import)
    return ap


def _quiet_stdout() -> None:
    """Point stdout at /dev/null: the reader is gone, and flushing at exit must not fail."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # no file descriptor (e.g. captured by a test)
        pass


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``soagen`` console script."""
    from soagen.folders import OutputError

    args = parser().parse_args(argv)
    try:
        with _signals_raise(args.command):
            status = int(args.run(args))
            sys.stdout.flush()  # a closed pipe shows here, not at exit
            _checkpoint()  # an interrupt that CasADi caught and dropped
            return status
    except TopologyError as exc:
        print(f"soagen: {exc}", file=sys.stderr)
        return 2
    except OutputError as exc:
        print(f"soagen: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        _quiet_stdout()
        return 128 + 13
    except OSError as exc:
        print(
            f"soagen: {exc.filename or ''}: {exc.strerror or exc} (check the path and permissions)",
            file=sys.stderr,
        )
        return 2
    except KeyboardInterrupt:
        _cancel_watchdog()
        _report_once(_stop_line(args.command, signal.SIGINT))
        return 130
    except Terminated as exc:
        _cancel_watchdog()
        _report_once(_stop_line(args.command, exc.signum))
        return 128 + exc.signum
    except Exception:
        if _received:  # CasADi turned the interrupt into another error (e.g. a None result)
            _cancel_watchdog()
            _report_once(_stop_line(args.command, _received[0]))
            return 128 + _received[0]
        raise


if __name__ == "__main__":
    raise SystemExit(main())
