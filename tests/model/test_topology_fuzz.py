"""Property tests: mutated example files give a clean TopologyError or a valid Topology.

Each example in examples/ is loaded as plain data, mutated (keys deleted or renamed,
values replaced by wrong types, NaN, huge, negative or unicode values, nested garbage,
entries duplicated, values shared through YAML aliases or made cyclic), dumped back to
YAML and then mutated as text (lines duplicated, deleted or cut, characters inserted).
Whatever comes out, the loader must either accept it or raise one
:class:`~soagen.model.topology.TopologyError` whose text is one line naming the file (and a
line); any other exception is a bug. A smaller property runs ``soagen generate`` on
mutations: status 0 with a complete model folder, or status 2 with nothing written.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from soagen import cli
from soagen.model.expressions import evaluate_float
from soagen.model.parse import parse_topology
from soagen.model.topology import Topology, TopologyError

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = {p.name: p.read_text(encoding="utf-8") for p in sorted(ROOT.glob("examples/*.yaml"))}
FUNCTIONS = (
    "ode", "fd", "id", "mass_matrix", "bias", "joint_forces", "jacobian", "kinematics", "energy",
)  # fmt: skip
"""Functions every model has (trees add fd_composite, closed chains their closure outputs)."""

SPECIAL_VALUES: list[Any] = [
    None, True, False, 0, -1, 10**20, -(10**20), 10**400, 2**64,
    math.nan, math.inf, -math.inf, 1e300, -1e300, 1e13, -1.0, -1e-300, 0.0, 5e-324,
    "", " ", "revolute", "prismatic", "spherical", "fixed", "hinge", "zxz", "xxy", "xyz",
    "m1", "-m1", "l1/0", "sqrt(-1)", "(-1)**0.5", "atan2(1)", "sin", "pi", "10.0**400",
    "1e400", "2*1e400", "1" * 400, "9" * 5000, "lïnk", "名前", "a\nb", "x\x00y", "\ud800",
    "__import__('os')", "m1.real", "[1]", "{a: 1}", "*x", "&a b", "!!python/name:os.getcwd",
    "true", "null", "~", ".nan", "-.inf", "<<", "arms", "links", "name", "mass", "-" * 80 + "1",
]  # fmt: skip


@st.composite
def scalars(draw: st.DrawFn) -> Any:
    """Draw a YAML scalar, most often one of the nasty values of SPECIAL_VALUES."""
    kind = draw(st.integers(0, 9))  # explicit weights: one_of would seldom pick the list
    if kind < 6:
        return draw(st.sampled_from(SPECIAL_VALUES))
    if kind == 6:
        return draw(st.floats(allow_nan=True, allow_infinity=True))
    if kind == 7:
        return draw(st.integers(min_value=-(10**6), max_value=10**6))
    return draw(st.text(max_size=12))


SCALARS = scalars()
KEYS = st.one_of(
    st.sampled_from(["name", "type", "axis", "mass", "com", "inertia", "ixx", "value", "links"]),
    st.text(max_size=8),
)
GARBAGE = st.recursive(
    SCALARS,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(KEYS, inner, max_size=4),
    max_leaves=8,
)
DATA_OPS = (
    *["leaf"] * 6, "delete", "delete", "replace", "rename", "duplicate", "alias", "cycle", "swap",
    "number", "number",
)  # fmt: skip
TEXT_OPS = ("duplicate_line", "delete_line", "insert", "truncate", "anchor_cycle")


def _paths(
    node: Any, path: tuple[Any, ...] = (), seen: frozenset[int] = frozenset()
) -> list[tuple[Any, ...]]:
    """Every path into the plain data ``node``, parents first, not following cycles."""
    out = [path]
    if id(node) in seen:
        return out
    seen = seen | {id(node)}
    if isinstance(node, dict):
        for key, value in node.items():
            out += _paths(value, (*path, key), seen)
    elif isinstance(node, list):
        for i, value in enumerate(node):
            out += _paths(value, (*path, i), seen)
    return out


def _get(node: Any, path: tuple[Any, ...]) -> Any:
    for p in path:
        node = node[p]
    return node


def _mutate_data(draw: st.DrawFn, data: Any) -> Any:
    """One structural mutation of ``data`` (which it may replace wholesale)."""
    paths = _paths(data)
    op = draw(st.sampled_from(DATA_OPS))
    if op in ("leaf", "number"):
        leaves = [p for p in paths if p and not isinstance(_get(data, p), dict | list)]
        paths = leaves or paths
    path = draw(st.sampled_from(paths))
    if not path:  # the whole document
        return draw(GARBAGE) if op == "replace" else data
    parent, key = _get(data, path[:-1]), path[-1]
    if op == "leaf":
        parent[key] = draw(SCALARS)
    elif op == "delete":
        del parent[key]
    elif op == "replace":
        parent[key] = draw(GARBAGE)
    elif op == "rename" and isinstance(parent, dict):
        new = draw(KEYS | st.sampled_from(list(parent)))
        parent[new] = parent.pop(key)
    elif op == "duplicate" and isinstance(parent, list):
        parent.insert(key, copy.deepcopy(parent[key]))
    elif op == "alias":  # the same object twice: yaml.dump writes an anchor and an alias
        other = draw(st.sampled_from(paths))
        if other and other[: len(path)] != path:
            parent[key] = _get(data, other)
    elif op == "cycle":  # a container holding itself: a cyclic YAML alias
        value = parent[key]
        if isinstance(value, list):
            value.append(value)
        elif isinstance(value, dict):
            value[draw(KEYS)] = value
        else:
            parent[key] = [value]
            parent[key].append(parent[key])
    elif op == "swap":
        other = draw(st.sampled_from(paths))
        if other and other[: len(path)] != path and path[: len(other)] != other:
            other_parent = _get(data, other[:-1])
            parent[key], other_parent[other[-1]] = other_parent[other[-1]], parent[key]
    elif op == "number":  # a plausible or implausible change of a number
        value = parent[key]
        if isinstance(value, int | float) and not isinstance(value, bool) and abs(value) < 1e300:
            factor = draw(st.sampled_from([0.0, 0.5, 2.0, -1.0, 1e-9, 1e9, 1e15]))
            parent[key] = value * factor
    return data


def _mutate_text(draw: st.DrawFn, text: str) -> str:
    """One textual mutation of YAML ``text``."""
    lines = text.splitlines(keepends=True) or [""]
    op = draw(st.sampled_from(TEXT_OPS))
    i = draw(st.integers(0, len(lines) - 1))
    if op == "duplicate_line":  # usually a duplicate key or a duplicate list entry
        lines.insert(i, lines[i])
    elif op == "delete_line":
        del lines[i]
    elif op == "insert":
        pos = draw(st.integers(0, len(lines[i])))
        junk = draw(st.sampled_from([":", "- ", "{", "]", "'", '"', "\t", "&a ", "*a", "#", "\x07",
                                     "!!binary ", "<<: ", "  ", "\n", "\ufeff", "é"]))  # fmt: skip
        lines[i] = lines[i][:pos] + junk + lines[i][pos:]
    elif op == "truncate":
        pos = draw(st.integers(0, len(lines[i])))
        lines = [*lines[:i], lines[i][:pos]]
    elif op == "anchor_cycle":  # turn a value into a list that contains itself
        match = re.match(r"^(\s*[^\s:#][^:#]*:)\s+\S", lines[i])
        if match:
            lines[i] = f"{match.group(1)} &loop [*loop]\n"
    return "".join(lines)


@st.composite
def mutated_example(
    draw: st.DrawFn, data_mutations: int = 3, text_mutations: int = 2
) -> tuple[str, str]:
    """Draw (file name, YAML text): an example after some mutations.

    1 to ``data_mutations`` mutations of its data, then up to ``text_mutations`` of its text.
    """
    name = draw(st.sampled_from(sorted(EXAMPLES)))
    data: Any = yaml.safe_load(EXAMPLES[name])
    for _ in range(draw(st.integers(1, data_mutations))):
        data = _mutate_data(draw, data)
    text = yaml.safe_dump(data, allow_unicode=True, sort_keys=False, default_flow_style=None)
    for _ in range(draw(st.integers(0, text_mutations))):
        text = _mutate_text(draw, text)
    return name, text


OPTIONAL_KEYS = (
    "description", "gravity", "base", "tip", "com", "inertia", "offset", "rpy", "actuated",
    "stiffness", "damping", "unit", "ixy",
)  # fmt: skip


@st.composite
def mildly_mutated_example(draw: st.DrawFn) -> tuple[str, str]:
    """Draw (file name, YAML text): an example changed in a way that usually stays valid.

    A number scaled by a positive factor, an optional key deleted, or a link appended
    under a new name.
    """
    name = draw(st.sampled_from(sorted(EXAMPLES)))
    data: Any = yaml.safe_load(EXAMPLES[name])
    paths = _paths(data)
    has_links = any("links" in arm for arm in data["arms"])  # a URDF arm has none
    op = draw(st.sampled_from(["scale", "delete", "append"] if has_links else ["scale", "delete"]))
    if op == "scale":
        numbers = [p for p in paths if p and type(_get(data, p)) in (int, float)]
        path = draw(st.sampled_from(numbers))
        _get(data, path[:-1])[path[-1]] *= draw(st.sampled_from([0.5, 2.0, 3.0]))
    elif op == "delete":
        optional = [p for p in paths if p and p[-1] in OPTIONAL_KEYS]
        path = draw(st.sampled_from(optional))
        del _get(data, path[:-1])[path[-1]]
    else:
        links = next(arm["links"] for arm in data["arms"] if "links" in arm)
        extra = copy.deepcopy(links[draw(st.integers(0, len(links) - 1))])
        extra["name"] = "extra_link"
        extra["joint"].pop("name", None)
        extra["joint"]["type"] = draw(st.sampled_from(["revolute", "prismatic", "fixed"]))
        if extra["joint"]["type"] == "fixed":
            for key in ("axis", "actuated", "stiffness", "rest", "damping"):
                extra["joint"].pop(key, None)
        else:
            extra["joint"].setdefault("axis", [0, 0, 1])
        links.append(extra)
    return name, yaml.safe_dump(data, allow_unicode=True, sort_keys=False)


def check_outcome(text: str, file: str) -> Topology | TopologyError:
    """Parse; assert the outcome is a clean one-line error or a usable Topology."""
    try:
        topology = parse_topology(text, file)
    except TopologyError as exc:
        message = str(exc)
        assert "\n" not in message and "\r" not in message, message
        match = re.match(rf"{re.escape(file)}(?::(\d+))?: (.+) \((.+)\)$", message)
        assert match, message
        if match.group(1) is not None:
            breaks = len(re.findall("\r\n|[\r\n\x85\u2028\u2029]", text))  # YAML's line breaks
            assert 1 <= int(match.group(1)) <= breaks + 1, message
        assert exc.problem and exc.fix
        return exc
    assert isinstance(topology, Topology)
    assert len(topology.dof_names) == topology.nv == len(set(topology.dof_names))
    env = topology.parameter_defaults
    for arm in topology.arms:
        for link in arm.links:
            for value in (link.mass, *link.offset, *link.rpy, *link.com, *link.inertia.rows()[0]):
                assert math.isfinite(evaluate_float(value, env))
            assert evaluate_float(link.mass, env) >= 0
    return topology


SETTINGS = {
    "deadline": None,
    "derandomize": True,
    "database": None,
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large],
}


@settings(max_examples=600, **SETTINGS)
@given(mutated_example())
def test_mutated_examples_load_or_fail_cleanly(example: tuple[str, str]) -> None:
    name, text = example
    check_outcome(text, f"examples/{name}")


@settings(max_examples=300, **SETTINGS)
@given(st.sampled_from(sorted(EXAMPLES)), st.data())
def test_text_mutations_of_the_original_files(name: str, data: st.DataObject) -> None:
    text = EXAMPLES[name]
    for _ in range(data.draw(st.integers(1, 3))):
        text = data.draw(text_mutation(text))
    check_outcome(text, name)


@st.composite
def text_mutation(draw: st.DrawFn, text: str) -> str:
    """``text`` after one textual mutation."""
    return _mutate_text(draw, text)


def test_the_examples_themselves_are_valid() -> None:
    for name, text in EXAMPLES.items():
        assert isinstance(check_outcome(text, str(ROOT / "examples" / name)), Topology)


@settings(max_examples=15, **SETTINGS)
@given(mildly_mutated_example() | mutated_example(data_mutations=1, text_mutations=1))
def test_cli_generate_on_mutations(example: tuple[str, str]) -> None:
    name, text = example
    with tempfile.TemporaryDirectory() as tmp:
        source = Path(tmp) / "input" / name
        source.parent.mkdir()
        source.write_text(text, encoding="utf-8")
        shutil.copytree(ROOT / "examples" / "urdf", source.parent / "urdf")  # URDF arms
        parent = Path(tmp) / "models"
        parent.mkdir()
        out = parent / "model"
        stdout, stderr = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            status = cli.main(["generate", str(source), "--out", str(out), "--quiet"])
        expected = check_outcome(text, str(source))
        if status == 0:
            assert isinstance(expected, Topology)
            model = json.loads((out / "model.json").read_text(encoding="utf-8"))
            assert model["name"] == expected.name
            files = {p.name for p in out.iterdir()}
            prefix = expected.name
            assert {"model.json", "README.md", f"{prefix}.c", f"{prefix}.h"} <= files
            assert {f"{prefix}_{f}.casadi" for f in FUNCTIONS} <= files
            assert {model["functions"][f]["file"] for f in model["functions"]} <= files
            assert [p.name for p in parent.iterdir()] == ["model"]
        else:
            assert status == 2, stderr.getvalue()
            lines = stderr.getvalue().splitlines()
            if isinstance(expected, TopologyError):  # the parser's own one-line error
                assert lines == [f"soagen: {expected}"], stderr.getvalue()
            else:  # parsed, then refused by the build (closure, mass matrix): same format
                assert len(lines) == 1, stderr.getvalue()
                assert re.match(rf"soagen: {re.escape(str(source))}(:\d+)?: .+ \(.+\)$",
                                lines[0]), lines[0]  # fmt: skip
            assert "Traceback" not in stderr.getvalue()
            assert not out.exists()
            assert list(parent.iterdir()) == []  # no stray temporary folders
