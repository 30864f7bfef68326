"""User-caused failures of the ``soagen`` command: one row per case, in a table.

Each row runs the console script in a fresh process under a time limit and asserts the
exit status, a fragment of the one-line message, no Python traceback, and that nothing
the user had was changed and nothing temporary was left (``TMPDIR`` is a folder of the
test's own, and the folder beside ``--out`` is listed before and after). A new case is
one ``Case(...)`` line. Signal rows send the signal once the command has reached a
given point (a progress line on stderr, or a file appearing) and require the stop
within ``STOP_SECONDS``; a simulation stopped by Ctrl-C may write what it computed, marked
incomplete (soagen.runtime.scenario), and nothing else.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.conftest import EXAMPLES

TIMEOUT = 120.0
"""Seconds any one command may take: a hang fails the row."""

STOP_SECONDS = 5.0
"""From a signal to the exit. The CLI's watchdog acts 0.75 s after a signal (1.0-1.1 s
seen, idle machine); the rest is slack for a machine shared by several test runs (3.3 s
seen with four)."""

SOAGEN = (sys.executable, "-m", "soagen.cli")
"""The command, as the console script runs it, with this interpreter (whatever PATH says)."""

PENDULUM = str(EXAMPLES / "double_pendulum.yaml")
CART = str(EXAMPLES / "two_wheeled_cart.yaml")


def chain(n: int) -> str:
    """An n-link chain (axes cycling z, y, x): its generation takes seconds, not ms."""
    links = "".join(
        f"      - {{name: l{k}, joint: {{type: revolute, axis: {axis}}}, "
        f"offset: [0, 0, {1 if k else 0}], mass: 1, com: [0, 0, 0.5], "
        f"inertia: {{ixx: 0.1, iyy: 0.1, izz: 0.01}}}}\n"
        for k, axis in zip(range(n), ["[0, 0, 1]", "[0, 1, 0]", "[1, 0, 0]"] * n, strict=False)
    )
    return f"name: chain_{n}\narms:\n  - name: arm\n    links:\n{links}"


def processes_in(folder: Path) -> list[int]:
    """Processes whose working directory is ``folder`` (a child left running), Linux only."""
    pids = []
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            if Path(os.readlink(proc / "cwd")) == folder:
                pids.append(int(proc.name))
        except OSError:  # gone meanwhile, or not ours to read
            continue
    return pids


def snapshot(folder: Path) -> dict[str, bytes | None]:
    """Every entry below ``folder`` (files with their bytes, folders and links as None)."""
    out: dict[str, bytes | None] = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        out[rel] = p.read_bytes() if p.is_file() and not p.is_symlink() else None
    return out


@dataclass(frozen=True)
class Case:
    """One failure case: how to prepare it, the command, and what must come out."""

    name: str
    setup: Callable[[Path], None]
    """Makes the inputs in the work folder (the command's cwd)."""
    argv: tuple[str, ...]
    message: str
    """A fragment of the one line on stderr ('' for none expected)."""
    status: int
    signal: int | None = None
    signal_when: str = ""
    """Send ``signal`` once stderr shows this text, or (``file:GLOB``) a file matches."""
    shell: bool = False
    partial: str = ""
    """An output folder the command may write what it computed into, marked incomplete."""
    command: tuple[str, ...] = SOAGEN
    """The program run with ``argv`` (``GIL_SOAGEN``: soagen with a call holding the GIL)."""


def nothing(_work: Path) -> None:
    pass


def user_folder(work: Path) -> None:
    (work / "out" / "src").mkdir(parents=True)
    (work / "out" / "my_notes.txt").write_text("mine\n")
    (work / "out" / "src" / "main.c").write_text("int main(void) { return 0; }\n")


def user_file(work: Path) -> None:
    (work / "out").write_text("a file of mine\n")


def link_to_user_folder(work: Path) -> None:
    user_folder(work)
    (work / "link").symlink_to(work / "out")


def broken_link(work: Path) -> None:
    (work / "link").symlink_to(work / "nowhere")


def previous_model(work: Path) -> None:
    subprocess.run([*SOAGEN, "generate", PENDULUM, "--out", str(work / "out"), "--quiet"],
                   check=True, capture_output=True, timeout=TIMEOUT)  # fmt: skip


def previous_model_and_user_file(work: Path) -> None:
    previous_model(work)
    (work / "out" / "run.txt").write_text("dt 0.001\n")


def long_name(work: Path) -> None:
    text = (EXAMPLES / "double_pendulum.yaml").read_text()
    (work / "long.yaml").write_text(text.replace("name: double_pendulum", "name: " + "n" * 300))


def chain_file(work: Path) -> None:
    (work / "chain.yaml").write_text(chain(100))


def long_scenario(work: Path) -> None:
    text = (EXAMPLES / "scenarios" / "two_wheeled_cart_A.yaml").read_text()
    text = text.replace("duration: 1.5", "duration: 1000").replace("1e-10", "1e-12")
    (work / "long_run.yaml").write_text(text)


GIL_HOLDER = """
import sys
from pathlib import Path

import soagen.pipeline
from soagen import cli


def write_model_files(tmp, topology, built, extra, backend, target, progress, mpc):
    (Path(tmp) / "gil.marker").touch()
    if progress:
        progress("write: one call that holds the GIL")
    # hours in one C loop that holds the GIL and never looks at signals (sum of ints), as a
    # CasADi save or C generation of a large function can
    sum(range(10**13))


soagen.pipeline.write_model_files = write_model_files
sys.exit(cli.main(sys.argv[1:]))
"""
"""soagen whose writing stage is one C call that holds Python's GIL for minutes: no signal
handler or watchdog thread of that process can run meanwhile (soagen.isolate)."""

GIL_SOAGEN = (sys.executable, "gil_soagen.py")


def gil_holder(work: Path) -> None:
    (work / "gil_soagen.py").write_text(GIL_HOLDER)


def gil_holder_and_scenario(work: Path) -> None:
    gil_holder(work)
    short_scenario(work)


def short_scenario(work: Path) -> None:
    (work / "s.yaml").write_text("duration: 0.05\ninitial: {q: {upper: 0.3}}\n")


def user_folder_and_scenario(work: Path) -> None:
    user_folder(work)
    short_scenario(work)


def previous_run(work: Path) -> None:
    short_scenario(work)
    subprocess.run([*SOAGEN, "simulate", PENDULUM, "--scenario", str(work / "s.yaml"),
                    "--out", str(work / "out")], check=True, capture_output=True,
                   timeout=TIMEOUT)  # fmt: skip


def previous_run_and_user_file(work: Path) -> None:
    previous_run(work)
    (work / "out" / "notes.txt").write_text("mine\n")


CASES = [
    Case("out: a folder of the user's", user_folder,
         ("generate", PENDULUM, "--out", "out"), "holds no soagen model", 2),
    Case("out: same with --force", user_folder,
         ("generate", PENDULUM, "--out", "out", "--force"), "holds no soagen model", 2),
    Case("out: a file", user_file,
         ("generate", PENDULUM, "--out", "out", "--force"), "is a file, not a folder", 2),
    Case("out: a link to a folder of the user's", link_to_user_folder,
         ("generate", PENDULUM, "--out", "link", "--force"), "holds no soagen model", 2),
    Case("out: a broken link", broken_link,
         ("generate", PENDULUM, "--out", "link"), "broken symbolic link", 2),
    Case("out: a previous model, no --force", previous_model,
         ("generate", PENDULUM, "--out", "out"), "give --force to replace it", 2),
    Case("out: a previous model with a user's file", previous_model_and_user_file,
         ("generate", PENDULUM, "--out", "out", "--force"), "did not write (run.txt)", 2),
    Case("out: below a file", user_file,
         ("generate", PENDULUM, "--out", "out/model"), "is a file, not a folder", 2),
    Case("model name of 300 characters", long_name,
         ("generate", "long.yaml", "--out", "m"), "too long for its file names", 2),
    Case("simulate with a 300-character model name", long_name,
         ("simulate", "long.yaml", "--scenario", "s.yaml", "--out", "o"), "too long", 2),
    Case("simulate into a folder of the user's", user_folder_and_scenario,
         ("simulate", PENDULUM, "--scenario", "s.yaml", "--out", "out", "--force"),
         "holds no soagen run", 2),
    Case("simulate into a previous run, no --force", previous_run,
         ("simulate", PENDULUM, "--scenario", "s.yaml", "--out", "out"),
         "give --force to replace it", 2),
    Case("simulate into a previous run with a user's file", previous_run_and_user_file,
         ("simulate", PENDULUM, "--scenario", "s.yaml", "--out", "out", "--force"),
         "did not write (notes.txt)", 2),
    Case("schema into a closed pipe", nothing, ("schema",), "", 141, shell=True),
    Case("Ctrl-C while building", chain_file, ("generate", "chain.yaml", "--out", "m"),
         "interrupted", 130, signal.SIGINT, "bias forces"),
    Case("SIGTERM while building", chain_file, ("generate", "chain.yaml", "--out", "m"),
         "stopped by SIGTERM", 143, signal.SIGTERM, "forward dynamics"),
    Case("Ctrl-C while writing", chain_file, ("generate", "chain.yaml", "--out", "m"),
         "interrupted", 130, signal.SIGINT, "write mass_matrix"),
    Case("SIGTERM while writing", chain_file, ("generate", "chain.yaml", "--out", "m"),
         "stopped by SIGTERM", 143, signal.SIGTERM, "write fd"),
    Case("Ctrl-C inside a call that holds the GIL", gil_holder,
         ("generate", PENDULUM, "--out", "m"), "interrupted", 130, signal.SIGINT,
         "holds the GIL", command=GIL_SOAGEN),
    Case("SIGTERM inside a call that holds the GIL", gil_holder,
         ("generate", PENDULUM, "--out", "m"), "stopped by SIGTERM", 143, signal.SIGTERM,
         "holds the GIL", command=GIL_SOAGEN),
    Case("simulate: Ctrl-C inside a call that holds the GIL", gil_holder_and_scenario,
         ("simulate", PENDULUM, "--scenario", "s.yaml", "--out", "o"), "interrupted", 130,
         signal.SIGINT, "file:soagen-simulate-*/.model-tmp-*/gil.marker", command=GIL_SOAGEN),
    Case("Ctrl-C while simulating", long_scenario,
         ("simulate", CART, "--scenario", "long_run.yaml", "--out", "o"),
         "interrupted", 130, signal.SIGINT, "file:soagen-simulate-*/model/model.json",
         partial="o"),
    Case("SIGTERM while simulating", long_scenario,
         ("simulate", CART, "--scenario", "long_run.yaml", "--out", "o"),
         "stopped by SIGTERM", 143, signal.SIGTERM, "file:soagen-simulate-*/model/model.json"),
]  # fmt: skip


def run_case(case: Case, work: Path, tmpdir: Path) -> tuple[int, str, float]:
    """Run the command; return (status, stderr, seconds from the signal to the exit)."""
    env = {**os.environ, "TMPDIR": str(tmpdir)}
    if case.shell:  # the reader is gone before soagen writes (its start takes far longer):
        # `head -1` raced, as the 34 kB schema fits in the pipe's buffer before head exits
        command = " ".join(SOAGEN) + " schema | true; exit ${PIPESTATUS[0]}"
        run = subprocess.run(["bash", "-c", command], cwd=work, env=env,
                             capture_output=True, text=True, timeout=TIMEOUT)  # fmt: skip
        return run.returncode, run.stderr, 0.0
    proc = subprocess.Popen([*case.command, *case.argv], cwd=work, env=env, text=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)  # fmt: skip
    assert proc.stderr is not None
    try:
        lines: list[str] = []
        stopped_after = 0.0
        if case.signal is not None:
            deadline = time.monotonic() + TIMEOUT
            if case.signal_when.startswith("file:"):
                pattern = case.signal_when[5:]
                while not list(tmpdir.glob(pattern)):
                    assert proc.poll() is None and time.monotonic() < deadline, "ended early"
                    time.sleep(0.02)
                time.sleep(0.5)  # into the integration
            else:
                while True:
                    line = proc.stderr.readline()
                    assert line and time.monotonic() < deadline, f"no {case.signal_when!r}"
                    lines.append(line)
                    if case.signal_when in line:
                        break
            t0 = time.monotonic()
            proc.send_signal(case.signal)
            rest = proc.communicate(timeout=TIMEOUT)[1]
            stopped_after = time.monotonic() - t0
        else:
            rest = proc.communicate(timeout=TIMEOUT)[1]
    finally:  # a command that hangs must not outlive its row
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    lines.append(rest)
    return proc.returncode, "".join(lines), stopped_after


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_failure_case(case: Case, tmp_path: Path) -> None:
    work, tmpdir = tmp_path / "work", tmp_path / "tmp"
    work.mkdir()
    tmpdir.mkdir()
    case.setup(work)
    before = snapshot(work)
    status, stderr, stopped_after = run_case(case, work, tmpdir)
    assert "Traceback" not in stderr and "Exception ignored" not in stderr, stderr
    assert status == case.status, stderr
    report = [line for line in stderr.splitlines() if not line.startswith("[")]  # progress
    if case.message:
        assert len(report) == 1 and case.message in report[0], stderr
        assert report[0].startswith("soagen"), stderr
    else:
        assert report == [], stderr
    after = snapshot(work)
    if case.partial and case.partial in after:
        csv = after[f"{case.partial}/trajectory.csv"]
        assert csv is not None and csv.startswith(b"# incomplete"), csv[:200] if csv else csv
        after = {k: v for k, v in after.items() if k.split("/")[0] != case.partial}
    assert after == before, "the user's files changed or something was left"
    assert list(tmpdir.iterdir()) == [], "temporary files left behind"
    deadline = time.monotonic() + STOP_SECONDS  # a killed child is reaped by init meanwhile
    while processes_in(work.resolve()) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert processes_in(work.resolve()) == [], "a process of the command is still running"
    if case.signal is not None:
        assert stopped_after <= STOP_SECONDS, f"stopped {stopped_after:.2f} s after the signal"
