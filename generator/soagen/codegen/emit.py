"""Stage 6: write a model's files. No algebra happens here.

``DIR/<model>_<function>.casadi`` (``casadi.Function.load``), ``DIR/<model>.c`` and
``.h`` (CasADi's code generator), ``DIR/model.json`` (names, sizes, DOF, hashes) and
``DIR/README.md`` (from templates/). Files are written to a temporary folder beside DIR
and moved into place, so a failure never leaves a half-written model. Output is
byte-deterministic: sorted keys, no timestamps, no absolute paths.
"""

from __future__ import annotations

import importlib.resources
import json
import os
import re
from collections.abc import Callable, Mapping
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any

import casadi as ca
import jinja2

from soagen import __version__
from soagen.codegen.build import BuiltModel, operation_count
from soagen.codegen.discrete import MpcStages
from soagen.codegen.specs import FUNCTION_SPECS
from soagen.dynamics.analysis import RankReport
from soagen.model.topology import Topology


def template_root() -> Traversable:
    """The templates: package data ``soagen.templates`` (a wheel), or the checkout's templates/.

    pyproject.toml maps the top-level ``templates/`` folder to the package
    ``soagen.templates``, so a wheel carries them; an editable install (a path to
    ``generator/``) and a plain checkout find the folder beside ``generator/``.
    """
    try:
        return importlib.resources.files("soagen.templates")
    except ModuleNotFoundError:
        package = Path(str(importlib.resources.files("soagen")))  # generator/soagen
        return package.parents[1] / "templates"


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
            **(
                {"slip_tires": [arm.name for arm in topology.slip_arms]}
                if topology.slip_arms
                else {}
            ),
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
    describes the MPC stage functions in ``built.functions`` (:mod:`soagen.codegen.discrete`).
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
