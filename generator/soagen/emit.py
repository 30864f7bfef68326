"""Stage 6: write a model's files. No algebra happens here.

``DIR/<model>_<function>.casadi`` (``casadi.Function.load``), ``DIR/<model>.c`` and
``.h`` (CasADi's code generator), ``DIR/model.json`` (names, sizes, DOF, hashes) and
``DIR/README.md`` (from templates/). Files are written to a temporary folder beside DIR
and moved into place, so a failure never leaves a half-written model. Output is
byte-deterministic: sorted keys, no timestamps, no absolute paths.
"""

from __future__ import annotations

import contextlib
import importlib.resources
import json
import os
import re
import shutil
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator, Mapping
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any

import casadi as ca
import jinja2

from soagen import __version__
from soagen.analysis import RankReport
from soagen.build import FUNCTION_SPECS, BuiltModel, operation_count
from soagen.discrete import MpcStages
from soagen.topology import Topology


def template_root() -> Traversable:
    """The templates: package data ``soagen.templates`` (a wheel), or the checkout's templates/.

    pyproject.toml maps the top-level ``templates/`` folder to the package
    ``soagen.templates``, so a wheel carries them; an editable install (a path to
    ``generator/``) and a plain checkout find the folder beside ``generator/``.
    """
    try:
        return importlib.resources.files("soagen.templates")
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[2] / "templates"


def _load_template(name: str) -> str:
    path = template_root()
    for part in name.split("/"):  # one part at a time: a namespace package's MultiplexedPath
        path = path.joinpath(part)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise jinja2.TemplateNotFound(name) from None


def render_template(name: str, **fields: Any) -> str:
    """Render templates/``name``; a field the template uses but is not given is an error."""
    env = jinja2.Environment(
        loader=jinja2.FunctionLoader(_load_template),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        autoescape=False,
    )
    return env.get_template(name).render(**fields)


def dof_counts(topology: Topology, closure: RankReport | None) -> dict[str, int]:
    """Tree coordinates, real joints, pseudo joints, dependent and independent DOF."""
    n_joints = len(topology.state_dofs)
    locks = sum(1 for r in closure.rows if r < len(topology.pseudo_dofs)) if closure else 0
    dependent = (closure.rank - locks) if closure else 0
    return {
        "total": topology.nv,
        "joints": n_joints,
        "pseudo": len(topology.pseudo_dofs),
        "dependent": dependent,
        "independent": n_joints - dependent,
    }


def closure_description(report: RankReport | None) -> dict[str, Any] | None:
    """model.json's account of the closure rows: rank, redundant rows, self-stress."""
    if report is None:
        return None
    return {
        "rows": report.n_rows,
        "rank": report.rank,
        "independent_rows": list(report.rows),
        "redundant_rows": list(report.redundant),
        "self_stress_directions": [list(v) for v in report.self_stress],
        "self_stress_pose": list(report.stress_pose),
        "singular_values": list(report.singular_values),
    }


def model_description(
    topology: Topology, built: BuiltModel, backend: str, mpc: MpcStages | None = None
) -> dict[str, Any]:
    """The content of model.json: names and sizes of every input and output, DOF counts.

    With ``mpc`` (``soagen generate --mpc-step``) also the MPC stage functions and an
    ``mpc`` entry (step, method, state).
    """
    names = topology.state_names
    all_names = topology.dof_names
    functions = built.functions
    specs = [spec for spec in FUNCTION_SPECS if spec.name in functions and spec.applies(topology)]
    specs += list(mpc.specs) if mpc else []
    dof = dof_counts(topology, built.closure)
    description = {
        "closure": closure_description(built.closure),
        "partition": None
        if built.partition is None
        else {
            "independent": [names[k] for k in built.partition.independent],
            "dependent": [names[k] for k in built.partition.dependent],
            "condition_of_E_dep": float(f"{built.partition.condition:.4g}"),
        },
        "name": topology.name,
        "backend": backend,
        "description": topology.description,
        "soagen_version": __version__,
        "casadi_version": ca.__version__,
        "topology": {"file": Path(topology.source).name, "sha256": topology.sha256},
        "dof": dof,
        "arms": [
            {"name": arm.name, "links": [lk.name for lk in arm.links], "dof": arm.nv}
            for arm in topology.arms
        ],
        "indeterminate": list(built.indeterminate),
        "split_above": built.split_above or None,
        "names": {
            "q": list(topology.position_names),
            "qd": [f"{n}_d" for n in names],
            "tau": list(topology.input_names),
            "pseudo": [all_names[i] for i in topology.pseudo_dofs],
            "contacts": list(topology.contact_names),
            "outputs": [name for name, _ in topology.outputs],
            "p": [p.name for p in topology.parameters],
            "x": [*topology.position_names, *(f"{n}_d" for n in names)],
        },
        "parameters": [  # in the order of p (a list: model.json's mappings are sorted)
            {"name": p.name, "default": p.default, "unit": p.unit, "description": p.description}
            for p in topology.parameters
        ],
        "sizes": {
            "q": len(topology.position_names),
            "qd": len(names),
            "tau": len(topology.input_names),
            "p": len(topology.parameters),
            "x": len(topology.position_names) + len(names),
        },
        "functions": {
            spec.name: {
                "c_name": functions[spec.name].name(),
                "file": f"{topology.name}_{spec.name}.casadi",
                "doc": spec.doc,
                "inputs": {n: list(functions[spec.name].size_in(n)) for n in spec.inputs},
                "outputs": {
                    n: list(functions[spec.name].size_out(n))
                    for n in functions[spec.name].name_out()
                },
                "calls": spec.via or None,
                "instructions": operation_count(functions[spec.name]),
            }
            for spec in specs
        },
    }
    if mpc:
        description["mpc"] = mpc.description()
    return description


def write_model_files(
    folder: Path,
    topology: Topology,
    built: BuiltModel,
    extra: Mapping[str, str] | None = None,
    backend: str = "casadi",
    target: str = "model",
    progress: Callable[[str], None] | None = None,
    mpc: MpcStages | None = None,
) -> None:
    """Write every file of the model into the (new, empty) ``folder``.

    ``progress`` is told of each function as it is saved and added to the C code; ``mpc``
    describes the MPC stage functions in ``built.functions`` (:mod:`soagen.discrete`).
    """
    say = progress or (lambda _msg: None)
    functions = built.functions
    cg = ca.CodeGenerator(f"{topology.name}.c", {"with_header": True})
    for name, f in functions.items():
        say(f"write {name} (.casadi, C)")
        f.save(str(folder / f"{topology.name}_{name}.casadi"))
        cg.add(f)
    say(f"write {topology.name}.c and {topology.name}.h")
    cg.generate(str(folder) + os.sep)
    add_work_allocation_sizes(folder / f"{topology.name}.h")
    description = model_description(topology, built, backend, mpc)
    _write_text(folder / "model.json", json.dumps(description, indent=2, sort_keys=True) + "\n")
    rows = [
        {"name": name, **{k: v for k, v in info.items() if k != "instructions"}}
        for name, info in description["functions"].items()
    ]
    readme = render_template(
        "model_README.md.j2", model=description, functions=rows, backend=backend
    )
    _write_text(folder / "README.md", readme)
    for filename, text in (extra or {}).items():
        _write_text(folder / filename, text)
    if target == "c-runtime":
        write_c_runtime(folder, description, functions)


def closure_jacobian(closure: ca.Function, name: str) -> ca.Function:
    """``name(q, p) -> dr_dq``: the Jacobian in q of the closure residual (output 0).

    The C runtime's Gauss-Newton projection needs it (G is the velocity Jacobian, not
    the residual's derivative in q); the Python runtime takes the same Jacobian in CasADi.
    """
    sym = ca.SX.sym if closure.is_a("SXFunction") else ca.MX.sym
    q = sym("q", closure.sparsity_in(0))
    p = sym("p", closure.sparsity_in(1))
    residual = closure(q, p)[0]
    return ca.Function(name, [q, p], [ca.jacobian(residual, q)], ["q", "p"], ["dr_dq"])


def write_c_runtime(
    folder: Path, description: dict[str, Any], functions: Mapping[str, ca.Function]
) -> None:
    """simulate.c (fixed-step RK4 on the ode, closure projection, CSV) and its Makefile.

    Closed chains also get ``<model>_runtime.c`` and ``.h``, with the residual's
    Jacobian :func:`closure_jacobian`; ``<model>.c`` is the same for both targets.
    """
    names = description["names"]
    model = description["name"]
    closure = description["functions"].get("closure")
    closure_dq = f"{model}_closure_dq" if closure else None
    if closure:
        cg = ca.CodeGenerator(f"{model}_runtime.c", {"with_header": True})
        cg.add(closure_jacobian(functions["closure"], f"{model}_closure_dq"))
        cg.generate(str(folder) + os.sep)
        add_work_allocation_sizes(folder / f"{model}_runtime.h")
    fields = {
        "model": model,
        "ode": description["functions"]["ode"]["c_name"],
        "closure": closure["c_name"] if closure else None,
        "closure_dq": closure_dq,
        "nr": closure["outputs"]["residual"][0] if closure else 0,
        "nq": description["sizes"]["q"],
        "nv": description["sizes"]["qd"],
        "nx": description["sizes"]["x"],
        "nu": description["sizes"]["tau"],
        "np": description["sizes"]["p"],
        "names": names["x"],
    }
    _write_text(folder / "simulate.c", render_template("c_runtime/simulate.c.j2", **fields))
    _write_text(folder / "Makefile", render_template("c_runtime/Makefile.j2", **fields))


_HEADER_END = '#ifdef __cplusplus\n} /* extern "C" */\n#endif\n'


def add_work_allocation_sizes(header: Path) -> None:
    """Append ``<f>_SZ_IW_ALLOC`` and ``<f>_SZ_W_ALLOC`` (at least 1) to CasADi's header.

    CasADi's ``<f>_SZ_W`` and ``_SZ_IW`` can be 0, and ``casadi_real w[f_SZ_W]`` is then a
    zero-length array (an error under -pedantic-errors); the _ALLOC sizes are always usable.
    """
    text = header.read_text(encoding="utf-8")
    sizes = re.findall(r"^#define (\w+)_SZ_(IW|W) (\d+)$", text, flags=re.MULTILINE)
    lines = [
        "/* Added by soagen: work sizes to allocate, never 0 (a C array needs at least 1). */",
        *(f"#define {f}_SZ_{kind}_ALLOC {max(1, int(n))}" for f, kind, n in sizes),
    ]
    if not text.endswith(_HEADER_END):
        raise RuntimeError(f"{header.name}: CasADi's header does not end as expected")
    head = text[: -len(_HEADER_END)]
    _write_text(header, head + "\n".join(lines) + "\n" + _HEADER_END)


def _write_text(path: Path, text: str) -> None:
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(text)


class OutputError(Exception):
    """An output folder soagen must not write to: one line, with the fix."""


MODEL_FILES = frozenset({"model.json", "README.md", "Makefile", "simulate.c", "simulate"})
"""Fixed names of the files soagen writes (or the C runtime's Makefile builds) in a model folder."""

_MODEL_SUFFIXES = (".casadi", ".c", ".h", ".tex", ".txt", ".so", ".o")


def model_folder_name(folder: Path) -> str | None:
    """The model name if ``folder`` holds a soagen model (model.json's signature), else None.

    The signature: model.json is a JSON object with ``soagen_version``, ``casadi_version``,
    ``name`` and ``functions``, as :func:`model_description` writes it.
    """
    try:
        info = json.loads((folder / "model.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    keys = ("soagen_version", "casadi_version", "name", "functions")
    if not isinstance(info, dict) or not all(k in info for k in keys):
        return None
    return str(info["name"]) if isinstance(info["name"], str) else None


def foreign_files(folder: Path, name: str) -> list[str]:
    """Entries of a model folder that soagen did not write (sorted): user files, folders."""
    stems = (name, f"lib{name}")
    out = []
    for entry in sorted(folder.iterdir()):
        ours = entry.name in MODEL_FILES or (
            entry.name.startswith(stems) and entry.name.endswith(_MODEL_SUFFIXES)
        )
        if not ours or entry.is_symlink() or not entry.is_file():
            out.append(entry.name)
    return out


def check_output_dir(out_dir: Path, force: bool = False) -> Path:
    """The folder to write a model into (symbolic links resolved), or :class:`OutputError`.

    Accepted: a path that does not exist, an empty folder, and, with ``force``, a folder
    holding a previous soagen model and nothing else. Refused: a file, a broken link, a
    folder with anything soagen did not write. Nothing is changed here.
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
    name = model_folder_name(target)
    if name is None:
        raise OutputError(
            f"{shown}: folder is not empty and holds no soagen model (no model.json written "
            "by soagen); nothing was changed (choose a new or empty folder for --out)"
        )
    foreign = foreign_files(target, name)
    if foreign:
        listed = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
        raise OutputError(
            f"{shown}: holds a soagen model and files soagen did not write ({listed}); "
            "nothing was changed (move them out or choose another --out)"
        )
    if not force:
        raise OutputError(
            f"{shown}: holds a previous soagen model ({name}); nothing was changed "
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


def _move_entries(source: Path, target: Path) -> None:
    """Move every entry of ``source`` into the folder ``target`` (same file system)."""
    for entry in sorted(source.iterdir()):
        os.replace(entry, target / entry.name)


def replace_dir_atomically(out_dir: Path, fill: Callable[[Path], None], force: bool = True) -> None:
    """Call ``fill(tmp)`` on a fresh folder beside ``out_dir``, then move it into place.

    ``out_dir`` is first checked by :func:`check_output_dir` (a symbolic link is followed
    and its target replaced). If ``fill`` raises (signals included: a handler that raises),
    ``out_dir`` is left as it was and the temporary folder removed. The swap itself and
    the removals run with signals held, so no signal leaves a half-moved folder behind.
    An empty ``out_dir``, or one that holds the current directory, is kept and its files
    replaced instead (a shell in it keeps a valid working directory).
    """
    out_dir = check_output_dir(out_dir, force)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    with signals_deferred(), FOLDER_LOCK:
        tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}-tmp-", dir=out_dir.parent))
        _TEMPORARY.add(tmp)
    old: Path | None = None
    try:
        fill(tmp)
        with signals_deferred(), FOLDER_LOCK:
            check_output_dir(out_dir, force)  # unchanged since the start?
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
