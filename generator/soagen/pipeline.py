"""The straight path from a topology file to a model folder: load -> build -> emit."""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

from soagen.analysis import ClosureError
from soagen.build import BuiltModel, build_model
from soagen.emit import check_output_dir, replace_dir_atomically, write_model_files
from soagen.equations import MAX_SYMPY_DOF, eom_files
from soagen.topology import Topology, TopologyError, load_topology

MAX_MODEL_NAME = 100
"""Longest model name: it starts every file name (``<name>_<function>.casadi``), and file
systems allow 255 bytes."""


def check_model_name(topology: Topology) -> None:
    """A model name too long for its file names is the topology's one-line error."""
    if len(topology.name) <= MAX_MODEL_NAME:
        return
    line = None
    try:
        text = Path(topology.source).read_text(encoding="utf-8")
        line = next(
            (i for i, t in enumerate(text.splitlines(), 1) if re.match(r"name\s*:", t)), None
        )
    except OSError:
        pass
    raise TopologyError(
        topology.source,
        line,
        f"model name of {len(topology.name)} characters is too long for its file names",
        f"shorten it to at most {MAX_MODEL_NAME} characters",
    )


def build_checked(
    topology: Topology, progress: Callable[[str], None] | None = None, split_above: int = 0
) -> BuiltModel:
    """build_model, with a failed analysis reported as the topology's one-line error."""
    try:
        return build_model(topology, progress, split_above)
    except ClosureError as exc:
        raise TopologyError(topology.source, exc.line, str(exc), exc.fix) from exc


def generate(
    topology_file: str | Path,
    out_dir: str | Path,
    backend: str = "casadi",
    progress: Callable[[str], None] | None = None,
    target: str = "model",
    split_above: int = 0,
    force: bool = True,
    mpc_step: float | None = None,
) -> Topology:
    """Generate the model of ``topology_file`` into ``out_dir`` (replaced atomically).

    ``split_above`` > 0: functions of more operations go into C as pieces of at most that
    many (faster compilation of large models, slower calls: docs/benchmarks.md).
    ``out_dir`` must be new, empty, or (with ``force``) a previous model folder
    (:func:`soagen.emit.check_output_dir`): checked before any work, and again at the end.
    ``mpc_step`` (s): also the MPC stage functions of that RK4 step (:mod:`soagen.discrete`).
    """
    topology = load_topology(topology_file)
    check_model_name(topology)
    check_output_dir(Path(out_dir), force)
    if backend == "sympy" and topology.closed:
        raise TopologyError(
            str(topology_file),
            None,
            "the SymPy back end writes the equations of trees only (this model has loads "
            "or pseudo joints)",
            "use --backend casadi",
        )
    if backend == "sympy" and topology.nv > MAX_SYMPY_DOF:
        raise TopologyError(
            str(topology_file),
            None,
            f"{topology.nv} DOF is too many for the SymPy back end (at most {MAX_SYMPY_DOF})",
            "use --backend casadi",
        )
    built = build_checked(topology, progress, split_above)
    mpc = None
    if mpc_step is not None:
        from soagen.discrete import add_mpc_functions

        mpc = add_mpc_functions(built, topology, mpc_step, progress)
    extra = eom_files(topology, progress) if backend == "sympy" else {}
    if progress:
        progress(f"writing {out_dir}")
    replace_dir_atomically(
        Path(out_dir),
        lambda tmp: write_model_files(tmp, topology, built, extra, backend, target, progress, mpc),
        force,
    )
    return topology
