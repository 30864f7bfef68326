"""Long work in a child process, so that a signal always stops it within a second.

Some CasADi calls hold Python's GIL for seconds to minutes (writing the C of a
1000-link chain: 5.6 s from Ctrl-C to the exit was measured on a 300-link chain, while
the watchdog thread of :mod:`soagen.cli` waited for the GIL). No signal handler and no
other thread of that process runs meanwhile. :func:`run_isolated` runs such work in a
forked child and waits for it in a loop that signal handlers interrupt at once: the
exception a handler raises in the parent kills the child (SIGKILL, which no call can hold
off), and the parent's own cleanup then removes the child's temporary folder. The child's
progress messages and its result (or its exception) come back through a pipe, so the
parent stays the only process that talks to the user.

Where ``fork`` does not exist (Windows) the work runs in this process, as before.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import multiprocessing
import pickle
import signal
import sys
import threading
import traceback
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import TypeVar

T = TypeVar("T")

Progress = Callable[[str], None]

POLL_SECONDS = 0.05
"""How often the parent looks at the pipe while the child works (s)."""

_CHILDREN: set[multiprocessing.process.BaseProcess] = set()
_CHILDREN_LOCK = threading.Lock()


class ChildFailed(RuntimeError):
    """The child process died without a result (killed from outside, out of memory, a crash)."""


def kill_children() -> None:
    """Kill every child of :func:`run_isolated` still running (before a forced exit)."""
    with _CHILDREN_LOCK:
        for child in _CHILDREN:
            with contextlib.suppress(Exception):
                child.kill()


def _die_with_parent() -> None:
    """Ask Linux to SIGKILL this process when its parent dies (prctl PR_SET_PDEATHSIG)."""
    if not sys.platform.startswith("linux"):
        return
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # 1 = PR_SET_PDEATHSIG


def _child_main(work: Callable[[Progress], object], pipe: Connection) -> None:
    """Run ``work`` in the child; send ('progress', text)..., then ('ok' | 'error', value)."""
    for name in ("SIGINT", "SIGTERM", "SIGHUP"):
        if hasattr(signal, name):  # the parent decides; Ctrl-C reaches the whole group
            signal.signal(getattr(signal, name), signal.SIG_IGN)
    _die_with_parent()

    def progress(message: str) -> None:
        pipe.send(("progress", message))

    try:
        outcome: tuple[str, object] = ("ok", work(progress))
    except BaseException as exc:
        outcome = ("error", exc)
    try:
        pipe.send(outcome)
    except (pickle.PicklingError, TypeError, AttributeError):
        # a result or an exception that does not pickle: its text, as a crash report
        value = outcome[1]
        text = (
            "".join(traceback.format_exception(value))
            if isinstance(value, BaseException)
            else f"the result of the work does not pickle: {type(value).__name__}"
        )
        pipe.send(("error", ChildFailed(text)))
    finally:
        pipe.close()


def _receive(
    child: multiprocessing.process.BaseProcess, pipe: Connection, progress: Progress
) -> tuple[str, object]:
    """Relay the child's progress until its outcome arrives; return ('ok'|'error', value)."""
    while True:
        if pipe.poll(POLL_SECONDS):
            try:
                kind, value = pipe.recv()
            except EOFError:
                child.join()
                raise ChildFailed(
                    f"the generation process ended without a result (exit code {child.exitcode})"
                ) from None
            except Exception as exc:  # pickled there, but cannot be rebuilt here
                raise ChildFailed(f"the child's outcome could not be read: {exc!r}") from None
            if kind != "progress":
                return kind, value
            progress(value)
        elif not child.is_alive() and not pipe.poll(0):
            raise ChildFailed(
                f"the generation process ended without a result (exit code {child.exitcode})"
            )


def run_isolated(work: Callable[[Progress], T], progress: Progress | None = None) -> T:
    """``work(progress)`` in a forked child process; its result, or its exception raised here.

    ``progress`` receives the child's messages in this process (a handler raising here,
    e.g. a checkpoint after a signal, stops the work). Any exception raised while
    waiting (KeyboardInterrupt from Ctrl-C, a SIGTERM handler's) kills the child first.
    The result and exceptions must pickle (soagen's errors do).
    """
    say = progress or (lambda _message: None)
    if "fork" not in multiprocessing.get_all_start_methods():
        return work(say)
    context = multiprocessing.get_context("fork")
    receiving, sending = context.Pipe(duplex=False)
    child = context.Process(target=_child_main, args=(work, sending), daemon=True)
    with _CHILDREN_LOCK:
        child.start()
        _CHILDREN.add(child)
    sending.close()
    try:
        kind, value = _receive(child, receiving, say)
    finally:
        if child.is_alive():
            child.kill()
        child.join()
        with _CHILDREN_LOCK:
            _CHILDREN.discard(child)
        receiving.close()
    if isinstance(value, BaseException) and kind == "error":
        raise value
    return value  # type: ignore[return-value]
