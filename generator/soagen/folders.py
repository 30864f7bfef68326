"""Output folders that never lose a user's files: checks, temporary folders, atomic swaps, signals.

A folder is written only if it does not exist, is empty, or (with ``force``) holds
soagen's own previous output and nothing else, recognised by its signature file; the new
content is made in a temporary folder beside it and swapped in with SIGINT, SIGTERM and
SIGHUP held, and every temporary folder is removed on every exit path.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path


class OutputError(Exception):
    """An output folder soagen must not write to: one line, with the fix."""


@dataclass(frozen=True)
class OutputKind:
    """What soagen writes into one kind of output folder, and how it recognises its own.

    ``signature`` is the file whose JSON object (with the keys ``keys``) marks the folder
    as soagen's; ``name_key`` names the thing it holds. A file is soagen's if its name is
    one of ``fixed`` or starts with that name (or ``lib`` and the name) and ends with one
    of ``suffixes``.
    """

    what: str
    signature: str
    keys: tuple[str, ...]
    name_key: str
    fixed: frozenset[str]
    suffixes: tuple[str, ...] = ()

    def name_of(self, folder: Path) -> str | None:
        """The held thing's name if ``folder`` carries this kind's signature, else None."""
        try:
            info = json.loads((folder / self.signature).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if not isinstance(info, dict) or not all(k in info for k in self.keys):
            return None
        name = info.get(self.name_key)
        return name if isinstance(name, str) else None

    def foreign_files(self, folder: Path, name: str) -> list[str]:
        """Entries of ``folder`` that soagen did not write (sorted): user files, folders."""
        stems = (name, f"lib{name}")
        out = []
        for entry in sorted(folder.iterdir()):
            ours = entry.name in self.fixed or (
                bool(self.suffixes)
                and entry.name.startswith(stems)
                and entry.name.endswith(self.suffixes)
            )
            if not ours or entry.is_symlink() or not entry.is_file():
                out.append(entry.name)
        return out


MODEL_FOLDER = OutputKind(
    "soagen model",
    "model.json",
    ("soagen_version", "casadi_version", "name", "functions"),
    "name",
    frozenset({"model.json", "README.md", "Makefile", "simulate.c", "simulate"}),
    (".casadi", ".c", ".h", ".tex", ".txt", ".so", ".o"),
)
"""A model folder of ``soagen generate`` (model.json as codegen.emit writes it)."""

RUN_FOLDER = OutputKind(
    "soagen run",
    "run.json",
    ("soagen_version", "model", "scenario"),
    "model",
    frozenset({"run.json", "trajectory.csv", "trajectory.png", "animation.html"}),
)
"""A run folder of ``soagen simulate`` (run.json as runtime.outputs writes it)."""


def check_output_dir(out_dir: Path, force: bool = False, kind: OutputKind = MODEL_FOLDER) -> Path:
    """The folder to write ``kind``'s output into (links resolved), or :class:`OutputError`.

    Accepted: a path that does not exist, an empty folder, and, with ``force``, a folder
    holding a previous output of the same kind and nothing else. Refused: a file, a broken
    link, a folder with anything soagen did not write. Nothing is changed here.
    """
    out_dir = Path(out_dir)
    if out_dir.is_symlink() and not out_dir.exists():
        raise OutputError(
            f"{out_dir}: is a broken symbolic link (remove it or choose another --out)"
        )
    target = out_dir.resolve()
    shown = str(out_dir) if target == out_dir.absolute() else f"{out_dir} (-> {target})"
    if not target.exists():
        above = next(a for a in target.parents if a.exists())
        if not above.is_dir():
            raise OutputError(f"{shown}: {above} is a file, not a folder (choose another --out)")
        return target
    if not target.is_dir():
        raise OutputError(f"{shown}: is a file, not a folder (choose another --out)")
    if not any(target.iterdir()):
        return target
    name = kind.name_of(target)
    if name is None:
        raise OutputError(
            f"{shown}: folder is not empty and holds no {kind.what} (no {kind.signature} "
            "written by soagen); nothing was changed (choose a new or empty folder for --out)"
        )
    foreign = kind.foreign_files(target, name)
    if foreign:
        listed = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
        raise OutputError(
            f"{shown}: holds a {kind.what} and files soagen did not write ({listed}); "
            "nothing was changed (move them out or choose another --out)"
        )
    if not force:
        raise OutputError(
            f"{shown}: holds a previous {kind.what} ({name}); nothing was changed "
            "(give --force to replace it)"
        )
    return target


_SIGNALS = tuple(getattr(signal, s) for s in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, s))


_TEMPORARY: set[Path] = set()
"""Temporary folders of this process that a stop must remove (:func:`remove_temporaries`)."""


FOLDER_LOCK = threading.RLock()
"""Held while folders are swapped or removed: a last-resort exit waits for it."""


@contextlib.contextmanager
def temporary_folder(path: Path) -> Iterator[Path]:
    """Register ``path`` for :func:`remove_temporaries` while the block runs."""
    with FOLDER_LOCK:
        _TEMPORARY.add(path)
    try:
        yield path
    finally:
        with FOLDER_LOCK:
            _TEMPORARY.discard(path)


def remove_temporaries() -> None:
    """Remove every registered temporary folder (before a forced exit on a signal)."""
    with FOLDER_LOCK:
        for path in sorted(_TEMPORARY):
            shutil.rmtree(path, ignore_errors=True)
        _TEMPORARY.clear()


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold SIGINT, SIGTERM and SIGHUP until the block ends (a swap of folders, a cleanup).

    A signal arriving meanwhile is delivered (and its handler raises) after the block.
    """
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


@contextlib.contextmanager
def replaced_at_the_end(path: Path) -> Iterator[Path]:
    """A temporary name beside ``path``, renamed onto it when the block ends normally.

    A file is never half-written: an interruption leaves the previous one (or none), and
    the temporary file is removed. The rename itself holds the signals.
    """
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        yield tmp
        with signals_deferred():
            os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _move_entries(source: Path, target: Path) -> None:
    """Move every entry of ``source`` into the folder ``target`` (same file system)."""
    for entry in sorted(source.iterdir()):
        os.replace(entry, target / entry.name)


def replace_dir_atomically(
    out_dir: Path,
    fill: Callable[[Path], None],
    force: bool = True,
    kind: OutputKind = MODEL_FOLDER,
) -> None:
    """Call ``fill(tmp)`` on a fresh folder beside ``out_dir``, then move it into place.

    ``out_dir`` is first checked by :func:`check_output_dir` (a symbolic link is followed
    and its target replaced). If ``fill`` raises (signals included: a handler that raises),
    ``out_dir`` is left as it was and the temporary folder removed. The swap itself and
    the removals run with signals held, so no signal leaves a half-moved folder behind.
    An empty ``out_dir``, or one that holds the current directory, is kept and its files
    replaced instead (a shell in it keeps a valid working directory).
    """
    out_dir = check_output_dir(out_dir, force, kind)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    with signals_deferred(), FOLDER_LOCK:
        tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}-tmp-", dir=out_dir.parent))
        _TEMPORARY.add(tmp)
    old: Path | None = None
    try:
        fill(tmp)
        with signals_deferred(), FOLDER_LOCK:
            check_output_dir(out_dir, force, kind)  # unchanged since the start?
            cwd = Path.cwd().resolve()
            if out_dir.is_dir() and (not any(out_dir.iterdir()) or out_dir in (cwd, *cwd.parents)):
                # an empty folder, or one a shell is in, stays: the files move, not the folder
                old = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}-old-", dir=out_dir.parent))
                _TEMPORARY.add(old)
                _move_entries(out_dir, old)
                try:
                    _move_entries(tmp, out_dir)
                except BaseException:
                    _move_entries(out_dir, tmp)  # the new files back out, the old ones in
                    _move_entries(old, out_dir)
                    raise
                tmp.rmdir()
                shutil.rmtree(old)
                return
            if out_dir.exists():
                old = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}-old-", dir=out_dir.parent))
                os.replace(out_dir, old / "model")
            try:
                os.replace(tmp, out_dir)
            except BaseException:
                if old is not None:
                    os.replace(old / "model", out_dir)
                    old.rmdir()
                raise
            if old is not None:
                _TEMPORARY.add(old)
                shutil.rmtree(old)
    except BaseException:
        with signals_deferred(), FOLDER_LOCK:
            shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        with FOLDER_LOCK:
            _TEMPORARY.discard(tmp)
            if old is not None:
                _TEMPORARY.discard(old)
