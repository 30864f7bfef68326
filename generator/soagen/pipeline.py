"""The straight path from a topology file to a model folder: load -> build -> emit."""

from __future__ import annotations

from pathlib import Path

from soagen.codegen.build import BuiltModel, build_model
from soagen.codegen.emit import write_model_files
from soagen.codegen.equations import MAX_SYMPY_DOF, eom_files
from soagen.dynamics.analysis import ClosureError
from soagen.folders import check_output_dir, replace_dir_atomically
from soagen.isolate import Progress, run_isolated
from soagen.model.parse import load_topology
from soagen.model.topology import Topology, TopologyError


def build_checked(
    topology: Topology, progress: Progress | None = None, split_above: int = 0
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
    progress: Progress | None = None,
    target: str = "model",
    split_above: int = 0,
    force: bool = True,
    mpc_step: float | None = None,
    isolated: bool = False,
) -> Topology:
    """Generate the model of ``topology_file`` into ``out_dir`` (replaced atomically).

    ``split_above`` > 0: functions of more operations go into C as pieces of at most that
    many (faster compilation of large models, slower calls: docs/benchmarks.md).
    ``out_dir`` must be new, empty, or (with ``force``) a previous model folder
    (:func:`soagen.folders.check_output_dir`): checked before any work, and again at the end.
    ``mpc_step`` (s): also the MPC stage functions of that RK4 step
    (:mod:`soagen.codegen.discrete`). ``isolated``: build and write in a child process
    (:func:`soagen.isolate.run_isolated`), so that a signal stops generation within a
    second even inside a long CasADi call; progress still reaches ``progress`` here.
    """
    topology = load_topology(topology_file)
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

    def write(tmp: Path, say: Progress | None) -> None:
        built = build_checked(topology, say, split_above)
        mpc = None
        if mpc_step is not None:
            from soagen.codegen.discrete import add_mpc_functions

            mpc = add_mpc_functions(built, topology, mpc_step, say)
        extra = eom_files(topology, say) if backend == "sympy" else {}
        if say:
            say(f"writing {out_dir}")
        write_model_files(tmp, topology, built, extra, backend, target, say, mpc)

    def fill(tmp: Path) -> None:
        if isolated:
            run_isolated(lambda say: write(tmp, say), progress)
        else:
            write(tmp, progress)

    replace_dir_atomically(Path(out_dir), fill, force)
    return topology
