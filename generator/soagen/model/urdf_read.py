"""Reading a URDF file for :mod:`soagen.model.urdf`: its elements' lines, then yourdfpy's model.

The URDF is read with yourdfpy (no scene graph, no meshes); lxml (yourdfpy's XML parser)
gives the line of every element for the one-line errors ``file:line: problem (fix)``, and
checks first, strictly, what yourdfpy would misread or default silently: numbers that are
not finite, a ``<joint>`` without its parent or child, an ``<inertial>`` without its
mass or an inertia entry, duplicate names. Joint origins are kept as written (``xyz`` in
m, ``rpy`` in rad) so that a chain without fixed joints copies them exactly.
"""

from __future__ import annotations

import hashlib
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from soagen.model.topology import TopologyError


@dataclass
class _Source:
    """The URDF file, its element lines, its raw origins, and yourdfpy's model."""

    file: str
    lines: dict[tuple[str, str], int]
    origins: dict[str, tuple[list[float], list[float]]]
    model: Any

    def error(self, kind: str, name: str, problem: str, fix: str) -> TopologyError:
        """A TopologyError at the line of element ``<kind name=...>`` of the URDF."""
        return TopologyError(self.file, self.lines.get((kind, name)), problem, fix)


def _numbers(text: str | None, count: int) -> list[float] | None:
    """``count`` finite floats of an attribute, or None if it does not hold them."""
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        return None
    if len(values) != count or not all(math.isfinite(v) for v in values):
        return None
    return values


_NUMERIC_ATTRIBUTES: dict[str, tuple[tuple[str, int], ...]] = {
    "origin": (("xyz", 3), ("rpy", 3)),
    "axis": (("xyz", 3),),
    "mass": (("value", 1),),
    "inertia": tuple((k, 1) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")),
    "limit": (("lower", 1), ("upper", 1), ("velocity", 1), ("effort", 1)),
    "dynamics": (("damping", 1), ("friction", 1)),
    "mimic": (("multiplier", 1), ("offset", 1)),
}


_CACHE: dict[tuple[str, str], _Source] = {}
"""Parsed URDFs by (path, sha256 of the bytes): two arms of one file parse it once."""


def _read(file: str) -> _Source:
    """Parse the URDF ``file`` (cached by content): one-line errors at the URDF's lines.

    lxml (strict) gives the lines and checks what yourdfpy would misread or default
    silently (numbers, a missing inertia entry); yourdfpy then reads the same bytes.
    """
    path = Path(file)
    try:
        exists = path.is_file()
    except (OSError, ValueError, UnicodeError):  # a NUL byte, an unencodable name, ...
        exists = False
    if not exists:
        raise TopologyError(
            file,
            None,
            "no such URDF file",
            "check the path (relative to the topology file)",
        )
    try:  # lxml ships no type stubs, and types-lxml is not a dependency of soagen:
        import yourdfpy
        from lxml import etree  # type: ignore[import-untyped]
    except ImportError as exc:
        raise TopologyError(
            file,
            None,
            f"reading URDF arms needs yourdfpy ({exc})",
            "pip install yourdfpy==0.0.60",
        ) from exc

    try:
        data = path.read_bytes()
    except OSError as exc:
        raise TopologyError(file, None, f"cannot read: {exc}", "check the path") from exc
    key = (file, hashlib.sha256(data).hexdigest())
    if key in _CACHE:
        return _CACHE[key]
    parser = etree.XMLParser(remove_blank_text=True, resolve_entities=False, no_network=True)
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as exc:
        raise TopologyError(
            file, exc.lineno, f"not valid XML: {exc.msg}", "fix the URDF's XML syntax"
        ) from exc
    if root.tag != "robot":
        raise TopologyError(
            file,
            root.sourceline,
            f"the top element is <{root.tag}>, not <robot>",
            "give a URDF file",
        )
    lines: dict[tuple[str, str], int] = {}
    origins: dict[str, tuple[list[float], list[float]]] = {}
    for element in root:
        if element.tag not in ("link", "joint"):
            continue
        name = element.get("name")
        if not name:
            raise TopologyError(
                file,
                element.sourceline,
                f"a <{element.tag}> has no name",
                "give it a name attribute",
            )
        if (element.tag, name) in lines:
            raise TopologyError(
                file,
                element.sourceline,
                f"duplicate {element.tag} name {name!r} (first on line "
                f"{lines[(element.tag, name)]})",
                f"give every {element.tag} its own name",
            )
        lines[(element.tag, name)] = element.sourceline
        if element.tag == "joint":
            for tag in ("parent", "child"):
                sub = element.find(tag)
                if sub is None or not sub.get("link"):
                    raise TopologyError(
                        file,
                        element.sourceline,
                        f"joint {name!r} has no <{tag} link=...>",
                        f"name its {tag} link",
                    )
        for sub in element.iter():
            for attribute, count in _NUMERIC_ATTRIBUTES.get(sub.tag, ()):
                text = sub.get(attribute)
                if text is not None and _numbers(text, count) is None:
                    raise TopologyError(
                        file,
                        sub.sourceline,
                        f"<{sub.tag} {attribute}={text!r}> of {element.tag} {name!r} is not "
                        f"{count} finite number{'s' if count > 1 else ''}",
                        "write plain decimal numbers separated by spaces",
                    )
        inertia = element.find("inertial/inertia") if element.tag == "link" else None
        if element.tag == "link" and element.find("inertial") is not None:
            missing = [
                k for k in ("ixx", "iyy", "izz") if inertia is None or inertia.get(k) is None
            ]
            if element.find("inertial/mass") is None or missing:
                what = (
                    "<mass value=...>"
                    if element.find("inertial/mass") is None
                    else (f"inertia {missing[0]}")
                )
                raise TopologyError(
                    file,
                    element.find("inertial").sourceline,
                    f"the <inertial> of link {name!r} has no {what}",
                    "give the mass and all six inertia entries (ixx ixy ixz iyy iyz izz)",
                )
        if element.tag == "joint":
            origin = element.find("origin")
            xyz = _numbers(origin.get("xyz", "0 0 0"), 3) if origin is not None else [0.0] * 3
            rpy = _numbers(origin.get("rpy", "0 0 0"), 3) if origin is not None else [0.0] * 3
            origins[name] = (xyz or [0.0] * 3, rpy or [0.0] * 3)
    try:
        model = yourdfpy.URDF.load(
            io.BytesIO(data),
            build_scene_graph=False,
            build_collision_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
        )
    except Exception as exc:  # a third-party parser: whatever it raises is one line
        raise TopologyError(
            file, None, f"yourdfpy cannot read it: {type(exc).__name__}: {exc}", "check the URDF"
        ) from exc
    if len(_CACHE) >= 32:
        _CACHE.clear()
    _CACHE[key] = _Source(file, lines, origins, model)
    return _CACHE[key]
