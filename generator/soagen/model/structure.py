"""The document's structure: JSON Schema validation with one-line messages, and names.

:func:`_check_structure` validates the plain data of a topology file against
:data:`soagen.model.schema.SCHEMA` and reports the first violation (in line order) as
the most specific :class:`~soagen.model.topology.TopologyError` it can explain (an
unknown key with its closest allowed one, a missing key, a wrong type, ...);
:func:`_check_names` checks the names in full (JSON Schema's ``$`` allows a newline).
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Mapping
from typing import Any

import jsonschema

from soagen.model.expressions import show
from soagen.model.schema import SCHEMA
from soagen.model.topology import NAME_PATTERN, TopologyError
from soagen.model.yaml_lines import _kind_of, _Located, _where

_EXPECTED = {
    "object": "a mapping (key: value)",
    "array": "a list [...]",
    "string": "a string",
    "number": "a number",
    "boolean": "true or false",
    "null": "nothing",
}


MAX_MODEL_NAME = 100
"""Longest model name: it starts every file name (``<name>_<function>.casadi``), and file
systems allow 255 bytes."""


def _expected(types: Any) -> str:
    names = types if isinstance(types, list) else [types]
    if sorted(names) == ["number", "string"]:
        return "a number or an expression such as 2*l"
    return " or ".join(_EXPECTED[n] if n in _EXPECTED else n for n in names)


def _schema_error(err: jsonschema.ValidationError, doc: _Located) -> TopologyError:
    """Return the TopologyError for one (leaf) schema violation."""
    path = tuple(err.absolute_path)
    where = _where(path)
    instance = err.instance
    if err.validator == "additionalProperties" and isinstance(instance, dict):
        allowed = sorted(err.schema.get("properties", {}))
        extra = sorted(set(instance) - set(allowed))
        key = extra[0] if extra else "?"
        close = difflib.get_close_matches(key, allowed, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        return doc.error(
            (*path, key),
            f"unknown key {show(key)} in {where}",
            f"{hint}allowed keys: {', '.join(allowed)}",
        )
    if err.validator == "required" and isinstance(instance, dict):
        missing = [k for k in err.validator_value if k not in instance] or ["?"]
        return doc.error(path, f"{where} has no {missing[0]!r}", f"add the key {missing[0]!r}")
    if err.validator == "enum":
        options = ", ".join(str(o) for o in err.validator_value)
        what = "joint type" if path and path[-1] == "type" else "value"
        return doc.error(
            path, f"{where}: unknown {what} {show(str(instance))}", f"use one of: {options}"
        )
    if err.validator == "pattern" and isinstance(instance, str):
        if "propertyNames" in err.absolute_schema_path:
            path, where = (*path, instance), "parameter name"
        if path and path[-1] == "sequence":
            return doc.error(
                path,
                f"{where}: {show(instance)} is not a rotation sequence",
                "use three of the letters x, y, z, e.g. zxy",
            )
        return doc.error(
            path,
            f"{where}: {show(instance)} is not a valid name",
            "use ASCII letters, digits and _, not starting with a digit",
        )
    if err.validator in ("minItems", "maxItems") and isinstance(instance, list):
        if err.validator_value == 3 and err.schema.get("maxItems") == 3:
            return doc.error(
                path, f"{where} has {len(instance)} values, not 3", "write a 3-vector [x, y, z]"
            )
        return doc.error(path, f"{where} is an empty list", "give at least one entry")
    if err.validator == "type":
        return doc.error(
            path,
            f"{where}: expected {_expected(err.validator_value)}, got {_kind_of(instance)}",
            "fix the value; see docs/topology.md",
        )
    return doc.error(path, f"{where}: {show(err.message, 80)}", "see docs/topology.md")


def _check_structure(data: Any, doc: _Located) -> None:
    validator = jsonschema.Draft202012Validator(SCHEMA)
    errors = list(validator.iter_errors(data))
    if not errors:
        return
    lines = [doc.line(tuple(e.absolute_path)) or 0 for e in errors]
    first = min(lines)  # the first problem in line order, explained as specifically as can be
    leaf = jsonschema.exceptions.best_match(
        [e for e, line in zip(errors, lines, strict=True) if line == first]
    )
    while leaf.context:  # descend into oneOf to the most specific explanation
        same_place = [e for e in leaf.context if e.absolute_path == leaf.absolute_path]
        if leaf.validator == "oneOf" and all(e.validator == "type" for e in same_place):
            types = [
                t
                for e in same_place
                for t in (
                    e.validator_value
                    if isinstance(e.validator_value, list)
                    else [e.validator_value]
                )
            ]
            if len(same_place) == len(leaf.context):  # every alternative has the wrong type
                expected = _expected(types) if len(types) > 1 else _expected(types[0])
                if "array" in types and "number" in types:
                    expected = "a number, an expression, or a list of them (one per DOF)"
                path = tuple(leaf.absolute_path)
                raise doc.error(
                    path,
                    f"{_where(path)}: expected {expected}, got {_kind_of(leaf.instance)}",
                    "fix the value; see docs/topology.md",
                )
        leaf = jsonschema.exceptions.best_match(leaf.context)
    raise _schema_error(leaf, doc)


def _check_names(data: Mapping[str, Any], doc: _Located) -> None:
    """Names must match :data:`NAME_PATTERN` in full (JSON Schema's ``$`` allows a newline)."""
    paths: list[tuple[Any, ...]] = [("name",)]
    paths += [("parameters", name) for name in data.get("parameters") or {}]
    for i, load in enumerate(data.get("loads", [])):
        paths.append(("loads", i, "name"))
        paths += [("loads", i, "grasps", j, "arm") for j in range(len(load["grasps"]))]
    for a, arm in enumerate(data["arms"]):
        paths.append(("arms", a, "name"))
        for k, link in enumerate(arm["links"]):
            paths += [("arms", a, "links", k, "name"), ("arms", a, "links", k, "joint", "name")]
            sequence = link["joint"].get("sequence")
            if sequence is not None and not re.fullmatch("[xyz]{3}", sequence):
                raise doc.error(
                    ("arms", a, "links", k, "joint", "sequence"),
                    f"{show(sequence)} is not a rotation sequence",
                    "use three of the letters x, y, z, e.g. zxy",
                )
    for path in paths:
        if path[0] == "parameters":
            name: Any = path[1]
        else:
            node: Any = data
            for p in path[:-1]:
                node = node[p]
            if path[-1] not in node:
                continue
            name = node[path[-1]]
        if not NAME_PATTERN.fullmatch(name):
            raise doc.error(
                path,
                f"{_where(path)}: {show(name)} is not a valid name",
                "use ASCII letters, digits and _, not starting with a digit",
            )
    if isinstance(data.get("name"), str) and len(data["name"]) > MAX_MODEL_NAME:
        raise doc.error(
            ("name",),
            f"model name of {len(data['name'])} characters is too long for its file names",
            f"shorten it to at most {MAX_MODEL_NAME} characters",
        )
