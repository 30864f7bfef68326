"""The straight path from a topology file to a model folder: load -> build -> emit."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from soagen.analysis import ClosureError
from soagen.build import BuiltModel, build_model
from soagen.emit import replace_dir_atomically, write_model_files
from soagen.equations import MAX_SYMPY_DOF, eom_files
from soagen.topology import Topology, TopologyError, load_topology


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
) -> Topology:
    """Generate the model of ``topology_file`` into ``out_dir`` (replaced atomically).

    ``split_above`` > 0: functions of more operations go into C as pieces of at most that
    many (faster compilation of large models, slower calls: docs/benchmarks.md).
    """
    topology = load_topology(topology_file)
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
    extra = eom_files(topology, progress) if backend == "sympy" else {}
    if progress:
        progress(f"writing {out_dir}")
    replace_dir_atomically(
        Path(out_dir), lambda tmp: write_model_files(tmp, topology, built, extra, backend, target)
    )
    return topology
