"""Stage 6: write a model's files. No algebra happens here.

``DIR/<model>_<function>.casadi`` (``casadi.Function.load``), ``DIR/<model>.c`` and
``.h`` (CasADi's code generator), ``DIR/model.json`` (names, sizes, DOF, hashes) and
``DIR/README.md`` (from templates/). Files are written to a temporary folder beside DIR
and moved into place, so a failure never leaves a half-written model. Output is
byte-deterministic: sorted keys, no timestamps, no absolute paths.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import casadi as ca
import jinja2

from soagen import __version__
from soagen.analysis import RankReport
from soagen.build import FUNCTION_SPECS, BuiltModel, operation_count
from soagen.topology import Topology

TEMPLATE_DIR = Path(__file__).resolve().parents[2] / "templates"


def render_template(name: str, **fields: Any) -> str:
    """Render templates/``name``; a field the template uses but is not given is an error."""
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATE_DIR),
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
        "singular_values": list(report.singular_values),
    }


def model_description(topology: Topology, built: BuiltModel, backend: str) -> dict[str, Any]:
    """The content of model.json: names and sizes of every input and output, DOF counts."""
    names = topology.state_names
    all_names = topology.dof_names
    functions = built.functions
    specs = [spec for spec in FUNCTION_SPECS if spec.name in functions and spec.applies(topology)]
    dof = dof_counts(topology, built.closure)
    return {
        "closure": closure_description(built.closure),
        "partition": None
        if built.partition is None
        else {
            "independent": [names[k] for k in built.partition.independent],
            "dependent": [names[k] for k in built.partition.dependent],
            "condition_of_E_dep": float(f"{built.partition.condition:.6g}"),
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
        "parameters": {
            p.name: {"default": p.default, "unit": p.unit, "description": p.description}
            for p in topology.parameters
        },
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


def write_model_files(
    folder: Path,
    topology: Topology,
    built: BuiltModel,
    extra: Mapping[str, str] | None = None,
    backend: str = "casadi",
    target: str = "model",
) -> None:
    """Write every file of the model into the (new, empty) ``folder``."""
    functions = built.functions
    for name, f in functions.items():
        f.save(str(folder / f"{topology.name}_{name}.casadi"))
    cg = ca.CodeGenerator(f"{topology.name}.c", {"with_header": True})
    for f in functions.values():
        cg.add(f)
    cg.generate(str(folder) + os.sep)
    description = model_description(topology, built, backend)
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
        write_c_runtime(folder, description)


def write_c_runtime(folder: Path, description: dict[str, Any]) -> None:
    """simulate.c (fixed-step RK4 + CSV on the generated ode) and its Makefile."""
    names = description["names"]
    fields = {
        "model": description["name"],
        "ode": description["functions"]["ode"]["c_name"],
        "nx": description["sizes"]["x"],
        "nu": description["sizes"]["tau"],
        "np": description["sizes"]["p"],
        "names": names["x"],
    }
    _write_text(folder / "simulate.c", render_template("c_runtime/simulate.c.j2", **fields))
    _write_text(folder / "Makefile", render_template("c_runtime/Makefile.j2", **fields))


def _write_text(path: Path, text: str) -> None:
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(text)


def replace_dir_atomically(out_dir: Path, fill: Callable[[Path], None]) -> None:
    """Call ``fill(tmp)`` on a fresh folder beside ``out_dir``, then move it into place.

    If ``fill`` raises, ``out_dir`` is left as it was and the temporary folder removed.
    """
    out_dir = out_dir.resolve()
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}-tmp-", dir=out_dir.parent))
    try:
        fill(tmp)
        old = None
        if out_dir.exists():
            old = out_dir.with_name(f".{out_dir.name}.old-{os.getpid()}")
            os.replace(out_dir, old)
        os.replace(tmp, out_dir)
        if old is not None:
            shutil.rmtree(old)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
