"""soagen.isolate: work in a child process, its result, errors and progress in the parent."""

from __future__ import annotations

import os
import time

import pytest

from soagen.isolate import ChildFailed, Progress, run_isolated
from soagen.model.topology import TopologyError


def test_result_and_progress_come_back_in_order() -> None:
    seen: list[str] = []

    def work(say: Progress) -> dict[str, int]:
        for k in range(3):
            say(f"step {k}")
        return {"pid": os.getpid()}

    result = run_isolated(work, seen.append)
    assert seen == ["step 0", "step 1", "step 2"]
    assert result["pid"] != os.getpid()  # it did run elsewhere


def test_a_topology_error_arrives_as_itself() -> None:
    def work(_say: Progress) -> None:
        raise TopologyError("robot.yaml", 12, "mass -1 kg", "give a mass > 0")

    with pytest.raises(TopologyError) as caught:
        run_isolated(work)
    assert str(caught.value) == "robot.yaml:12: mass -1 kg (give a mass > 0)"
    assert caught.value.line == 12


def test_an_error_that_does_not_pickle_arrives_as_its_text() -> None:
    class Local(Exception):  # a local class cannot be pickled
        pass

    def work(_say: Progress) -> None:
        raise Local("deep inside")

    with pytest.raises(ChildFailed, match="deep inside"):
        run_isolated(work)


def _rebuild_in(pid: int) -> object:
    """Unpickling hook: only the process ``pid`` can rebuild the object."""
    if os.getpid() != pid:
        raise RuntimeError("this object lives in its own process only")
    return _Fragile()


class _Fragile:
    """Pickles anywhere, unpickles only in the process that made it."""

    def __reduce__(self) -> tuple[object, tuple[int]]:
        return _rebuild_in, (os.getpid(),)


def test_an_error_that_cannot_be_rebuilt_here_is_a_failure_with_its_text() -> None:
    """An outcome that fails to unpickle whatever pickling rules are installed.

    distributed's tblib registers every exception class, so an exception's own
    signature cannot be what fails.
    """

    def work(_say: Progress) -> None:
        raise ValueError("deep inside", _Fragile())

    with pytest.raises(ChildFailed, match="could not be read"):
        run_isolated(work)


def test_a_child_that_dies_is_a_failure_not_a_hang() -> None:
    def work(_say: Progress) -> None:
        os._exit(3)

    with pytest.raises(ChildFailed, match="exit code 3"):
        run_isolated(work)


def test_an_exception_in_the_parent_kills_the_child_at_once() -> None:
    """A handler raising in the parent (here the progress callback) ends a busy child."""
    pids: list[int] = []

    def work(say: Progress) -> None:
        say(str(os.getpid()))
        sum(range(10**13))  # hours, in C, with the GIL held

    def stop(message: str) -> None:
        pids.append(int(message))
        raise KeyboardInterrupt

    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        run_isolated(work, stop)
    assert time.monotonic() - start < 5.0
    with pytest.raises(ProcessLookupError):  # reaped: no such process any more
        os.kill(pids[0], 0)
