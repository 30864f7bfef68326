"""The line-tracking YAML loader: plain data from YAML text, and the line of every value.

:func:`load_yaml` reads YAML node by node (PyYAML's safe loader with YAML 1.2's floats,
no tags, no merge keys, limits on nesting and on the values aliases expand to) into
plain dicts, lists and scalars, and returns with them a :class:`_Located`: the line of
every document path (``("arms", 0, "links", 1, "mass")``), so that each later problem is
one :class:`~soagen.model.topology.TopologyError` ``file:line: problem (fix)``. The
topology parser and the scenario loader use it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from typing import Any

import yaml

from soagen.model.expressions import show
from soagen.model.topology import MAX_MAGNITUDE, TopologyError, _one_line

MAX_NESTING = 16
"""Deepest nesting of YAML lists and mappings accepted (a topology file needs 7)."""
MAX_VALUES = 100_000
"""Most YAML values accepted after expanding aliases (guards against alias bombs)."""

_MAP_TAG = "tag:yaml.org,2002:map"
_SEQ_TAG = "tag:yaml.org,2002:seq"
_MERGE_TAG = "tag:yaml.org,2002:merge"


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2's floats: ``1e-3``, ``-.00227``, ``+.5``, ``1.``.

    YAML 1.1 (PyYAML) needs a dot and a signed exponent (``1.0e-3``) for a float, reads
    ``1e-3`` as a string and ``-.5`` too (its leading-dot form has no sign); YAML 1.2 and
    JSON read them as numbers, as users expect. Shared by the scenario loader.
    """


YAML12_FLOAT = re.compile(
    r"""^(?:[-+]?(?:[0-9][0-9_]*\.[0-9_]*|\.[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)?
        |[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
    re.VERBOSE,
)
"""YAML 1.2 core schema floats (with YAML 1.1's digit separators ``_`` kept)."""

_Loader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:float"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", YAML12_FLOAT, list("-+0123456789."))
for _first in list("-+0123456789."):  # floats before ints, as in PyYAML's own order
    _Loader.yaml_implicit_resolvers[_first].sort(key=lambda r: r[0] != "tag:yaml.org,2002:float")


def _kind_of(value: Any) -> str:
    """How a YAML value reads in a message: ``a mapping``, ``the number 3``, ..."""
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, int | float):
        return f"the number {show(repr(value), 24)[1:-1]}"
    if isinstance(value, str):
        return f"the string {show(value)}"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, bytes):
        return "binary data"
    return f"a {type(value).__name__}"


def _where(path: Sequence[Any]) -> str:
    """Format a document path as ``arms[0].links[1].joint``."""
    out = ""
    for p in path:
        part = str(p) if len(str(p)) <= 40 else str(p)[:37] + "..."
        out += f"[{p}]" if isinstance(p, int) else (f".{part}" if out else part)
    return out or "the top level"


class _Located:
    """Plain data converted from a YAML node tree, with the line of every path."""

    def __init__(self, file: str) -> None:
        self.file = file
        self.lines: dict[tuple[Any, ...], int] = {}
        self.count = 0
        self._loader = _Loader("")

    def line(self, path: Sequence[Any]) -> int | None:
        """Line of ``path``, or of its nearest ancestor that has one."""
        path = tuple(path)
        while path not in self.lines and path:
            path = path[:-1]
        return self.lines.get(path)

    def error(self, path: Sequence[Any], problem: str, fix: str) -> TopologyError:
        """Return a :class:`TopologyError` at the line of ``path``."""
        return TopologyError(self.file, self.line(path), problem, fix)

    def at(self, node: yaml.Node, problem: str, fix: str) -> TopologyError:
        """Return a :class:`TopologyError` at the line where ``node`` starts."""
        return TopologyError(self.file, node.start_mark.line + 1, problem, fix)

    def convert(self, node: yaml.Node, path: tuple[Any, ...], stack: frozenset[int]) -> Any:
        """Plain Python data of ``node``; ``stack`` holds the ids of the enclosing nodes."""
        self.lines.setdefault(path, node.start_mark.line + 1)
        self.count += 1
        if self.count > MAX_VALUES:  # report it at the top-level key being expanded
            raise self.error(
                path[:1],
                f"the document holds more than {MAX_VALUES} values once aliases are expanded",
                "remove the YAML aliases (*name) that repeat large parts",
            )
        if id(node) in stack:
            raise self.error(path, "a YAML alias refers to itself", "remove the cyclic alias")
        if isinstance(node, yaml.ScalarNode):
            return self.scalar(node, path)
        if len(path) >= MAX_NESTING:
            raise self.error(
                path,
                f"lists and mappings nested more than {MAX_NESTING} deep",
                "check the brackets and aliases; a topology file nests 7 deep at most",
            )
        inner = stack | {id(node)}
        if isinstance(node, yaml.MappingNode):
            if node.tag != _MAP_TAG:
                raise self.at(node, f"unsupported YAML tag {show(node.tag)}", "remove the tag")
            out: dict[str, Any] = {}
            for key_node, value_node in node.value:
                out_key = self.key(key_node)
                if out_key in out:
                    raise self.at(key_node, f"duplicate key {show(out_key)}", "keep one of them")
                self.lines[(*path, out_key)] = key_node.start_mark.line + 1
                out[out_key] = self.convert(value_node, (*path, out_key), inner)
            return out
        if node.tag != _SEQ_TAG:
            raise self.at(node, f"unsupported YAML tag {show(node.tag)}", "remove the tag")
        return [self.convert(v, (*path, i), inner) for i, v in enumerate(node.value)]

    def key(self, node: yaml.Node) -> str:
        """Return the text of a mapping key, which must be a plain string."""
        if node.tag == _MERGE_TAG:
            raise self.at(node, "YAML merge keys (<<) are not supported", "write the keys out")
        if not isinstance(node, yaml.ScalarNode):
            raise self.at(node, "a list or mapping is used as a key", "keys must be plain names")
        key = self.scalar(node)
        if not isinstance(key, str):
            raise self.at(
                node,
                f"key {show(str(node.value))} is read as {_kind_of(key)}, not as a name",
                f'quote it ("{_one_line(str(node.value))}") or use another name',
            )
        return key

    def scalar(self, node: yaml.ScalarNode, path: tuple[Any, ...] = ()) -> Any:
        """Return the value of a YAML scalar; numbers must be finite and fit a float.

        ``path`` (where the value is) prefixes the problem, e.g. ``parameters.l: ``.
        """
        where = f"{_where(path)}: " if path else ""
        try:
            value = self._loader.construct_object(node)
        except (yaml.YAMLError, ValueError, OverflowError, TypeError) as exc:
            reason = getattr(exc, "problem", None) or str(exc).splitlines()[0]
            raise self.at(
                node,
                f"{where}cannot read the value {show(str(node.value))}: {reason}",
                "use plain YAML: numbers, strings, true/false, lists and mappings",
            ) from exc
        if isinstance(value, int | float) and not isinstance(value, bool):
            try:
                problem = "" if math.isfinite(float(value)) else "is not a finite number"
            except OverflowError:
                problem = "is too large for a number"
            if problem:
                raise self.at(
                    node,
                    f"{where}{show(str(node.value), 24)} {problem}",
                    f"write a finite number of magnitude at most {MAX_MAGNITUDE:g}",
                )
        return value


def load_yaml(text: str, file: str) -> tuple[Any, _Located]:
    """Plain data of YAML ``text`` (YAML 1.2 floats, limits, no tags) and its line index.

    Raises :class:`TopologyError` ``file:line: problem (fix)`` for what cannot be read.
    The scenario loader uses it too.
    """
    located = _Located(file)
    try:
        depth = 0  # the composer recurses per level: refuse absurd nesting before composing
        for event in yaml.parse(text, Loader=_Loader):
            if isinstance(event, yaml.CollectionStartEvent):
                depth += 1
                if depth > MAX_NESTING:
                    raise TopologyError(
                        file,
                        event.start_mark.line + 1,
                        f"lists and mappings nested more than {MAX_NESTING} deep",
                        "check the brackets; a topology file nests 7 deep at most",
                    )
            elif isinstance(event, yaml.CollectionEndEvent):
                depth -= 1
        node = yaml.compose(text, Loader=_Loader)
    except yaml.reader.ReaderError as exc:
        line: int | None = text.count("\n", 0, max(exc.position, 0)) + 1
        char = chr(exc.character) if isinstance(exc.character, int) else str(exc.character)
        raise TopologyError(
            file,
            line,
            f"not valid YAML: the character {char!a} is not allowed",
            "remove it, or write it as an escape in a double-quoted string",
        ) from exc
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        context = str(exc.context or "")
        if context and exc.context_mark is not None and exc.context_mark.line + 1 != line:
            context += f" (started on line {exc.context_mark.line + 1})"
        reason = ", ".join(s for s in (context, str(exc.problem or "")) if s) or "syntax error"
        raise TopologyError(
            file,
            line,
            f"not valid YAML: {reason}",
            "fix the YAML syntax: indentation, colons, brackets, quotes",
        ) from exc
    except yaml.YAMLError as exc:
        raise TopologyError(file, None, f"not valid YAML: {exc}", "fix the YAML syntax") from exc
    if node is None:
        raise TopologyError(file, 1, "the file is empty", "start from examples/*.yaml")
    return located.convert(node, (), frozenset()), located


__all__ = ["MAX_NESTING", "MAX_VALUES", "YAML12_FLOAT", "load_yaml"]
