"""Stage 1's entry points: topology YAML -> a validated, frozen :class:`Topology`.

:func:`parse_topology` (text) and :func:`load_topology` (a file) run the steps in order:
read the YAML with lines (:mod:`soagen.model.yaml_lines`), expand URDF arms
(:mod:`soagen.model.urdf`), check the structure (:mod:`soagen.model.structure`), build the
data classes (:mod:`soagen.model.builder`), check their meaning
(:mod:`soagen.model.checks`). :func:`check_parameter_values` rechecks a model's values
with other parameter values (a scenario's overrides).

Every problem is reported as one :class:`~soagen.model.topology.TopologyError` whose text
reads ``file:line: what is wrong (how to fix)``; the CLI prints it and exits with status 2.
docs/topology.md is the reference of the format.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path

from soagen.model.builder import _Builder, _parameters
from soagen.model.checks import (
    _check_forces,
    _check_grasps,
    _check_independent,
    _check_mass_properties,
    _check_supports,
    _check_unique_names,
)
from soagen.model.structure import _check_names, _check_structure
from soagen.model.topology import DEFAULT_GRAVITY, OUTPUT_NAMES_HELP, Topology, TopologyError
from soagen.model.urdf import expand_urdf_arms
from soagen.model.yaml_lines import _Located, load_yaml


def parse_topology(text: str, file: str = "<string>") -> Topology:
    """Parse and validate topology YAML ``text``; ``file`` names it in error messages.

    Raises :class:`TopologyError` for every problem, never another exception.
    """
    data, doc = load_yaml(text, file)
    data = expand_urdf_arms(data, doc)  # URDF arm entries -> the YAML arm form (docs)
    _check_structure(data, doc)
    _check_names(data, doc)
    parameters = _parameters(data, doc)
    builder = _Builder(doc, {p.name for p in parameters})
    topology = Topology(
        name=data["name"],
        description=data.get("description", ""),
        source=file,
        sha256=hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest(),
        gravity=builder.vec3(data.get("gravity"), ("gravity",), DEFAULT_GRAVITY),
        parameters=parameters,
        arms=tuple(builder.arm(s, ("arms", i)) for i, s in enumerate(data["arms"])),
        loads=tuple(builder.load(s, ("loads", i)) for i, s in enumerate(data.get("loads", []))),
        independent=tuple(data.get("independent", [])),
        forces=tuple(builder.force(s, ("forces", i)) for i, s in enumerate(data.get("forces", []))),
    )
    _check_unique_names(topology, doc)
    _check_grasps(topology, doc)
    _check_mass_properties(topology, doc)
    _check_supports(topology, doc)
    _check_independent(topology, doc)
    _check_forces(topology, doc)
    variables = frozenset(topology.output_variables)
    outputs = data.get("outputs") or {}
    return replace(
        topology,
        outputs=tuple(
            (name, builder.scalar(value, ("outputs", name), variables, OUTPUT_NAMES_HELP))
            for name, value in outputs.items()
        ),
    )


def check_parameter_values(topology: Topology, values: Mapping[str, float]) -> str | None:
    """Recheck ``topology`` with some parameters set to ``values``: None, or the problem.

    The same rules as at loading (masses >= 0, inertias positive semidefinite and obeying
    the triangle inequality, rates >= 0, finite values of physical size, every joint moving
    some mass), e.g. for a scenario's parameter overrides. The problem is one line naming
    the topology file's entry that breaks a rule.
    """
    bad = [name for name, v in values.items() if not math.isfinite(v)]
    if bad:
        return f"parameter {bad[0]!r} is not a finite number"
    changed = replace(
        topology,
        parameters=tuple(
            replace(p, default=float(values.get(p.name, p.default))) for p in topology.parameters
        ),
    )
    doc = _Located(topology.source)
    try:
        _check_grasps(changed, doc)
        _check_mass_properties(changed, doc)
        _check_forces(changed, doc)
    except TopologyError as exc:
        return f"{exc.problem} in {exc.file} ({exc.fix})"
    return None


def load_topology(path: str | Path) -> Topology:
    """Read, parse and validate the topology file at ``path``."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise TopologyError(str(path), None, "no such file", "check the path") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise TopologyError(
            str(path), None, f"cannot read: {exc}", "give a UTF-8 YAML file"
        ) from exc
    return parse_topology(text, str(path))


__all__ = ["check_parameter_values", "load_topology", "parse_topology"]
