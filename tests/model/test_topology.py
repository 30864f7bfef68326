"""Topology loader: error reports, the CLI's exit status, the examples of docs/topology.md.

Every error must be one line ``file:line: problem (fix)`` with the exact line; the CLI must
exit with status 2 and write nothing.

The bad inputs are edits of :data:`BASE`, whose line numbers are fixed: ``edit(L10=...)``
replaces line 10, ``edit(L18=None)`` deletes it, and a replacement may span several lines
(the lines after it then move down).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import jsonschema
import pytest

from soagen import cli
from soagen.model.parse import load_topology, parse_topology
from soagen.model.schema import SCHEMA
from soagen.model.topology import Topology, TopologyError

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs" / "topology.md"
EXAMPLES = sorted((ROOT / "examples").glob("*.yaml"))

BASE = """\
name: model
parameters:
  m: {value: 1.0, unit: kg}
  l: 0.5
arms:
  - name: arm
    links:
      - name: l1
        joint: {type: revolute, axis: [0, 0, 1], actuated: true}
        mass: m
        com: [0, 0, l]
        inertia: {ixx: 0.1, iyy: 0.1, izz: 0.1}
      - name: l2
        joint:
          type: spherical
          stiffness: [1, 2, 3]
        offset: [0, 0, l]
        mass: 0.5
    tip: {position: [0, 0, 0.1]}
"""

SECOND_ARM = """\
  - name: {name}
    links:
      - name: {link}
        joint: {{type: prismatic, axis: [1, 0, 0]}}
        mass: 1"""


def edit(**lines: str | None) -> str:
    """Return BASE with line ``Ln`` replaced by the given text, or deleted for ``None``."""
    out = BASE.splitlines()
    for key, text in sorted(lines.items(), key=lambda kv: -int(kv[0][1:])):
        index = int(key[1:]) - 1
        if text is None:
            del out[index]
        else:
            out[index] = text
    return "\n".join(out) + "\n"


@dataclass(frozen=True)
class Bad:
    """A bad input, the line its error must name, and words of the problem and the fix."""

    id: str
    text: str
    line: int | None
    problem: str
    fix: str


J1 = "        joint: {type: revolute, axis: [0, 0, 1], actuated: true}"
# fmt: off
CASES: list[Bad] = [
    # --- unknown keys and values
    Bad("unknown key", edit(L11="        com: [0, 0, l]\n        colour: red"), 12,
        "unknown key 'colour' in arms[0].links[0]", "allowed keys: com, inertia, joint"),
    Bad("misspelt key", edit(L10="        mas: m"), 10,
        "unknown key 'mas'", "did you mean 'mass'?"),
    Bad("unknown top-level key", "name: m\nmoving_base: true\narms: []\n", 2,
        "unknown key 'moving_base' in the top level", "allowed keys: arms, description"),
    Bad("unknown joint key", edit(L16="          stiffness: [1, 2, 3]\n          friction: 1"), 17,
        "unknown key 'friction' in arms[0].links[1].joint", "allowed keys: actuated, axis"),
    Bad("unknown parameter key", edit(L3="  m: {value: 1.0, units: kg}"), 3,
        "unknown key 'units' in parameters.m", "did you mean 'unit'?"),
    Bad("unknown joint type", edit(L9=J1.replace("revolute", "hinge")), 9,
        "unknown joint type 'hinge'", "use one of: revolute, prismatic, spherical, fixed"),
    Bad("closed chain joint type", edit(L15="          type: loop"), 15,
        "unknown joint type 'loop'", "use one of"),
    # --- joints
    Bad("zero axis", edit(L9=J1.replace("[0, 0, 1]", "[0, 0, 0]")), 9,
        "axis [0, 0, 0] has no direction", "give a nonzero vector"),
    Bad("tiny axis", edit(L9=J1.replace("[0, 0, 1]", "[0, 1e-12, 0]")), 9,
        "has no direction", "nonzero"),
    Bad("axis of two", edit(L9=J1.replace("[0, 0, 1]", "[0, 1]")), 9,
        "axis has 2 values, not 3", "write a 3-vector"),
    Bad("axis expression", edit(L9=J1.replace("[0, 0, 1]", "[0, 0, l]")), 9,
        "axis[2]: expected a number, got the string 'l'", "fix the value"),
    Bad("revolute without axis", edit(L9="        joint: {type: revolute}"), 9,
        "revolute joint without an axis", "add axis: [x, y, z]"),
    Bad("spherical with axis", edit(L15="          type: spherical\n          axis: [1, 0, 0]"),
        16, "a spherical joint takes no axis", "remove the axis key"),
    Bad("revolute with sequence", edit(L9=J1.replace("}", ", sequence: zxy}")), 9,
        "a revolute joint takes no sequence", "remove the sequence key"),
    Bad("bad sequence letters", edit(L15="          type: spherical\n          sequence: abc"),
        16, "'abc' is not a rotation sequence", "use three of the letters x, y, z"),
    Bad("repeated sequence axis", edit(L15="          type: spherical\n          sequence: xxy"),
        16, "sequence 'xxy' repeats an axis", "no neighbours equal"),
    Bad("sequence with newline",
        edit(L15='          type: spherical\n          sequence: "zxy\\n"'), 16,
        "'zxy\\n' is not a rotation sequence", "x, y, z"),
    Bad("stiffness list too long", edit(L16="          stiffness: [1, 2, 3, 4]"), 16,
        "has 4 values for a 3-DOF joint", "give 3 values in the list, or one value"),
    Bad("empty per-DOF list", edit(L16="          stiffness: []"), 16,
        "stiffness is an empty list", "give at least one entry"),
    Bad("per-DOF mapping", edit(L16="          stiffness: {a: 1}"), 16,
        "expected a number, an expression, or a list of them (one per DOF), got a mapping",
        "fix the value"),
    Bad("negative stiffness", edit(L16="          stiffness: [1, -2, 3]"), 16,
        "joint 'l2' has a negative stiffness", "use rates >= 0"),
    Bad("negative damping parameter", edit(L16="          damping: -m"), 16,
        "joint 'l2' has a negative damping", "use rates >= 0"),
    Bad("fixed joint actuated", edit(L15="          type: fixed\n          actuated: true",
                                     L16=None), 16,
        "a fixed joint has no DOF for 'actuated'", "remove actuated"),
    Bad("fixed joint stiffness", edit(L15="          type: fixed"), 16,
        "a fixed joint has no DOF for 'stiffness'", "remove stiffness"),
    # --- masses and inertias
    Bad("negative mass", edit(L18="        mass: -0.5"), 18, "negative mass -0.5 kg", ">= 0"),
    Bad("negative mass parameter", edit(L3="  m: -2"), 10, "negative mass -2 kg", ">= 0"),
    Bad("negative inertia", edit(L12="        inertia: {ixx: -0.1, iyy: 0.1, izz: 0.1}"), 12,
        "inertia of link 'l1' is not positive semidefinite", "signs of the products"),
    Bad("not positive definite",
        edit(L12="        inertia: {ixx: 0.1, iyy: 0.1, izz: 0.1, ixy: 0.5}"), 12,
        "is not positive semidefinite (principal moments [-0.4, 0.1, 0.6])",
        "products of inertia"),
    Bad("triangle inequality", edit(L12="        inertia: {ixx: 0.1, iyy: 0.1, izz: 0.5}"), 12,
        "inertia of link 'l1' violates the triangle inequality (principal moments "
        "[0.1, 0.1, 0.5])", "larger than the sum of the other two"),
    Bad("inertia without mass", edit(L10="        mass: 0"), 12,
        "link 'l1' has inertia but no mass", "give it a mass or remove the inertia"),
    Bad("inertia missing izz", edit(L12="        inertia: {ixx: 0.1, iyy: 0.1}"), 12,
        "arms[0].links[0].inertia has no 'izz'", "add the key 'izz'"),
    Bad("massless tip joint", edit(L18="        mass: 0"), 14,
        "joint 'l2' moves only massless links", "give link 'l2' or a link after it a mass"),
    Bad("all massless", edit(L10="        mass: 0", L12=None, L18="        mass: 0"), 5,
        "every link is massless", "give the links their masses"),
    Bad("huge length", edit(L17="        offset: [0, 0, 1e13]"), 17,
        "arms[0].links[1].offset[2] evaluates to 1e+13", "magnitude at most 1e+12"),
    # --- expressions and parameters
    Bad("undefined parameter", edit(L11="        com: [0, 0, len]"), 11,
        "arms[0].links[0].com[2]: unknown parameter 'len'",
        "define it under parameters; defined are: l, m"),
    Bad("undefined parameter, block list",
        edit(L11="        com:\n          - 0\n          - 0\n          - 2 * lenght"), 14,
        "unknown parameter 'lenght'", "define it under parameters"),
    Bad("misspelt parameter", edit(L10="        mass: mm"), 10,
        "unknown parameter 'mm'", "did you mean 'm'?"),
    Bad("no parameters defined", "name: m\narms:\n  - name: a\n    links:\n      - name: l\n"
        "        joint: {type: fixed}\n        mass: 2*k\n", 7,
        "unknown parameter 'k'", "none are defined yet"),
    Bad("expression syntax", edit(L10="        mass: m +"), 10,
        "'m +' is not a number or an arithmetic expression", "write a number, a parameter name"),
    Bad("unknown function", edit(L10="        mass: exp(m)"), 10,
        "unknown function; use one of sin, cos, tan, sqrt, atan2", "write a number"),
    Bad("wrong argument count", edit(L10='        mass: "atan2(m)"'), 10,
        "atan2 takes 2 arguments, got 1", "write a number"),
    Bad("function as a value", edit(L10="        mass: sqrt"), 10,
        "sqrt is a function; call it as sqrt(x)", "write a number"),
    Bad("modulo operator", edit(L10="        mass: m % 2"), 10, "% not allowed", "write a number"),
    Bad("comparison", edit(L10="        mass: m > 1"), 10, "comparisons not allowed", "number"),
    Bad("attribute access", edit(L10="        mass: m.real"), 10, "attributes (a.b) not allowed",
        "number"),
    Bad("python call", edit(L10="        mass: __import__('os')"), 10, "unknown function",
        "number"),
    Bad("non-ASCII expression", edit(L10="        mass: m·2"), 10,
        "contains non-ASCII or control characters", "write a number"),
    Bad("empty expression", edit(L10='        mass: ""'), 10,
        "an empty string is not a number or an expression", "write a number"),
    Bad("division by zero", edit(L10="        mass: m/(l - 0.5)"), 10,
        "arms[0].links[0].mass divides by zero at the default values", "check the expression"),
    Bad("sqrt of negative", edit(L10="        mass: sqrt(-m)"), 10,
        "cannot be evaluated at the default values: math domain error", "check the expression"),
    Bad("complex power", edit(L10="        mass: (-m)**0.5"), 10,
        "the result is not a real number", "check the expression"),
    Bad("overflowing power", edit(L10="        mass: 10.0**400"), 10,
        "arms[0].links[0].mass overflows", "check the expression"),
    Bad("too long expression", edit(L10="        mass: " + "+".join(["m"] * 600)), 10,
        "is longer than 1000 characters", "write a number"),
    Bad("too deep expression", edit(L10="        mass: " + "-" * 60 + "m"), 10,
        "is nested more than 50 deep", "write a number"),
    Bad("reserved parameter pi", edit(L4="  pi: 3"), 4,
        "parameter name 'pi' is reserved", "choose another name"),
    Bad("reserved parameter keyword", edit(L4="  lambda: 3"), 4,
        "parameter name 'lambda' is reserved", "Python keywords"),
    Bad("parameter without value", edit(L3="  m: {unit: kg}"), 3,
        "parameters.m has no 'value'", "add the key 'value'"),
    Bad("parameter value expression", edit(L4="  l: 2*m"), 4,
        "parameters.l: expected a number or a mapping (key: value), got the string '2*m'",
        "fix the value"),
    Bad("parameter bad name", edit(L4="  2l: 0.5"), 4,
        "parameter name: '2l' is not a valid name", "not starting with a digit"),
    # --- names
    Bad("duplicate link name", edit(L13="      - name: l1"), 13,
        "duplicate link name 'l1' (first used on line 8)", "give every link its own name"),
    Bad("duplicate joint name", edit(L15="          type: spherical\n          name: l1"), 16,
        "duplicate joint name 'l1' (first used on line 8)", "give every joint its own name"),
    Bad("duplicate arm name", BASE + SECOND_ARM.format(name="arm", link="l3") + "\n", 20,
        "duplicate arm name 'arm' (first used on line 6)", "give every arm its own name"),
    Bad("duplicate link across arms", BASE + SECOND_ARM.format(name="arm2", link="l1") + "\n",
        22, "duplicate link name 'l1'", "own name"),
    Bad("link named as a load", edit(L13="      - name: load0"), 13,
        "link name 'load0' is the name the outputs give a load", "rename the link"),
    Bad("coordinate name clash", edit(L8="      - name: l2_1"), 13,
        "joints 'l2_1' and 'l2' both have a coordinate named 'l2_1'", "rename one joint"),
    Bad("unicode link name", edit(L8="      - name: lïnk"), 8,
        "arms[0].links[0].name: 'lïnk' is not a valid name", "use ASCII letters, digits and _"),
    Bad("unicode model name", "name: modèle\narms: []\n", 1,
        "name: 'modèle' is not a valid name", "ASCII letters"),
    Bad("unicode parameter name", edit(L4="  λ: 0.5"), 4,
        "parameter name: 'λ' is not a valid name", "ASCII letters"),
    Bad("name with trailing newline", edit(L6='  - name: "arm\\n"'), 6,
        "arms[0].name: 'arm\\n' is not a valid name", "ASCII letters"),
    Bad("name starting with digit", edit(L13="      - name: 2nd"), 13,
        "'2nd' is not a valid name", "not starting with a digit"),
    Bad("name with space", edit(L1="name: my model"), 1, "'my model' is not a valid name",
        "letters, digits and _"),
    # --- YAML
    Bad("duplicate YAML key", edit(L18="        mass: 0.5\n        mass: 0.6"), 19,
        "duplicate key 'mass'", "keep one of them"),
    Bad("duplicate parameter", edit(L4="  l: 0.5\n  m: 2"), 5, "duplicate key 'm'",
        "keep one of them"),
    Bad("unclosed flow mapping", edit(L12="        inertia: {ixx: 0.1, iyy: 0.1, izz: 0.1"), 13,
        "not valid YAML: while parsing a flow mapping (started on line 12)",
        "fix the YAML syntax"),
    Bad("bad indentation", edit(L11="       com: [0, 0, l]"), 11, "not valid YAML",
        "indentation"),
    Bad("unclosed quote", edit(L1='name: "model'), 20,
        "while scanning a quoted scalar (started on line 1)", "quotes"),
    Bad("tab indentation", edit(L4="\tl: 0.5"), 4, "found character '\\t'", "fix the YAML"),
    Bad("control character", edit(L1="name: mo\x07del"), 1,
        "the character '\\x07' is not allowed", "write it as an escape"),
    Bad("two documents", BASE + "---\nname: other\n", 20,
        "expected a single document in the stream (started on line 1), but found another "
        "document", "fix the YAML"),
    Bad("undefined alias", edit(L10="        mass: *mass"), 10, "found undefined alias 'mass'",
        "fix the YAML"),
    Bad("cyclic alias", "a: &x [*x]\n", 1, "a YAML alias refers to itself",
        "remove the cyclic alias"),
    Bad("cyclic alias in a link", edit(L11="        com: &c [0, 0, *c]"), 11,
        "a YAML alias refers to itself", "remove the cyclic alias"),
    Bad("alias bomb",
        "a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n"
        + "".join(f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n"
                  for p, c in zip("abcd", "bcde", strict=True))
        + "name: m\narms: []\n", 5, "more than 100000 values once aliases are expanded",
        "remove the YAML aliases"),
    Bad("deep nesting", "name: " + "[" * 40 + "]" * 40 + "\n", 1,
        "nested more than 16 deep", "check the brackets"),
    Bad("merge key", edit(L18="        mass: 0.5\n        <<: {com: [0, 0, 1]}"), 19,
        "YAML merge keys (<<) are not supported", "write the keys out"),
    Bad("python tag", edit(L18="        mass: !!python/object/apply:os.getcwd []"), 18,
        "unsupported YAML tag", "remove the tag"),
    Bad("python scalar tag", edit(L18="        mass: !!python/name:os.getcwd ''"), 18,
        "could not determine a constructor", "use plain YAML"),
    Bad("binary tag", edit(L18="        mass: !!binary aGVsbG8="), 18,
        "expected a number or an expression such as 2*l, got binary data", "fix the value"),
    Bad("invalid date", edit(L18="        mass: 2024-13-45"), 18,
        "cannot read the value '2024-13-45'", "use plain YAML"),
    Bad("boolean key", edit(L18="        mass: 0.5\n        on: 1"), 19,
        "key 'on' is read as the boolean true, not as a name", 'quote it ("on")'),
    Bad("list as key", edit(L18="        mass: 0.5\n        ? [a]\n        : 1"), 19,
        "a list or mapping is used as a key", "keys must be plain names"),
    Bad("empty file", "", 1, "the file is empty", "start from examples/*.yaml"),
    Bad("comments only", "# nothing here\n\n", 1, "the file is empty", "examples"),
    # --- numbers
    Bad("NaN mass", edit(L18="        mass: .nan"), 18, "'.nan' is not a finite number",
        "write a finite number"),
    Bad("infinite offset", edit(L17="        offset: [0, -.inf, l]"), 17,
        "'-.inf' is not a finite number", "write a finite number"),
    Bad("1.0e400", edit(L18="        mass: 1.0e400"), 18, "'1.0e400' is not a finite number",
        "write a finite number"),
    Bad("1e400", edit(L18="        mass: 1e400"), 18, "'1e400' is not a finite number",
        "write a finite number"),
    Bad("1e400 in an expression", edit(L18="        mass: 2*1e400"), 18,
        "the number '1e400' is too large", "write a number"),
    Bad("huge integer", edit(L18="        mass: 1" + "0" * 400), 18,
        "is too large for a number", "write a finite number"),
    Bad("integer with 5000 digits", edit(L18="        mass: " + "9" * 5000), 18,
        "cannot read the value", "use plain YAML"),
    Bad("NaN parameter", edit(L4="  l: .nan"), 4, "'.nan' is not a finite number",
        "write a finite number"),
    Bad("infinite axis", edit(L9=J1.replace("[0, 0, 1]", "[0, .inf, 1]")), 9,
        "'.inf' is not a finite number", "finite"),
    Bad("infinite gravity", "gravity: [0, 0, -.inf]\n" + BASE, 1, "not a finite number",
        "finite"),
    # --- types
    Bad("bool where number expected", edit(L18="        mass: true"), 18,
        "arms[0].links[1].mass: expected a number or an expression such as 2*l, "
        "got the boolean true", "fix the value"),
    Bad("yes where number expected", edit(L17="        offset: [0, yes, l]"), 17,
        "offset[1]: expected a number or an expression such as 2*l, got the boolean true",
        "fix the value"),
    Bad("number where bool expected", edit(L9=J1.replace("true", "1")), 9,
        "actuated: expected true or false, got the number 1", "fix the value"),
    Bad("list where number expected", edit(L18="        mass: [0.5]"), 18,
        "mass: expected a number or an expression such as 2*l, got a list", "fix the value"),
    Bad("null where number expected", edit(L18="        mass:"), 18, "got nothing (null)",
        "fix the value"),
    Bad("list where mapping expected", edit(L12="        inertia: [0.1, 0.1, 0.1]"), 12,
        "inertia: expected a mapping (key: value), got a list", "fix the value"),
    Bad("string where mapping expected", edit(L9="        joint: revolute"), 9,
        "joint: expected a mapping (key: value), got the string 'revolute'", "fix the value"),
    Bad("mapping where list expected", edit(L7="    links: {l1: 1}", **dict.fromkeys(
        [f"L{n}" for n in range(8, 19)])), 7,
        "arms[0].links: expected a list [...], got a mapping", "fix the value"),
    Bad("number where name expected", edit(L1="name: 5"), 1,
        "name: expected a string, got the number 5", "fix the value"),
    Bad("number where string expected", edit(L1="name: model\ndescription: 5"), 2,
        "description: expected a string, got the number 5", "fix the value"),
    Bad("vector of two", edit(L11="        com: [0, l]"), 11, "com has 2 values, not 3",
        "write a 3-vector [x, y, z]"),
    Bad("vector as scalar", edit(L11="        com: l"), 11, "com: expected a list [...]",
        "fix the value"),
    Bad("nested garbage", edit(L11="        com: [[0], {a: [1]}, 2]"), 11,
        "expected a number or an expression", "fix the value"),
    Bad("date where number expected", edit(L18="        mass: 2024-01-01"), 18,
        "got a date", "fix the value"),
    # --- required keys and top level
    Bad("missing mass", edit(L18=None), 13, "arms[0].links[1] has no 'mass'",
        "add the key 'mass'"),
    Bad("missing joint type", edit(L15=None), 14, "arms[0].links[1].joint has no 'type'",
        "add the key 'type'"),
    Bad("missing joint", edit(L9=None), 8, "arms[0].links[0] has no 'joint'",
        "add the key 'joint'"),
    Bad("missing model name", edit(L1=None), 1, "the top level has no 'name'",
        "add the key 'name'"),
    Bad("missing arms", "name: m\n", 1, "the top level has no 'arms'", "add the key 'arms'"),
    Bad("no arms", "name: m\narms: []\n", 2, "arms is an empty list", "at least one"),
    Bad("no links", edit(L7="    links: []", L8=None, L9=None, L10=None, L11=None, L12=None,
                         L13=None, L14=None, L15=None, L16=None, L17=None, L18=None), 7,
        "arms[0].links is an empty list", "at least one"),
    Bad("top level is a list", "- name: m\n- arms: []\n", 1,
        "the top level: expected a mapping (key: value), got a list", "fix the value"),
    Bad("top level is a string", "just some text\n", 1,
        "expected a mapping (key: value), got the string 'just some text'", "fix the value"),
    Bad("top level is null", "~\n", 1, "got nothing (null)", "fix the value"),
]
# fmt: on


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_error_reports_line_problem_and_fix(case: Bad) -> None:
    with pytest.raises(TopologyError) as info:
        parse_topology(case.text, "robot.yaml")
    err = info.value
    message = str(err)
    assert "\n" not in message and "\r" not in message
    assert err.line == case.line, message
    assert case.problem in err.problem, message
    assert case.fix in err.fix, message
    where = "robot.yaml" if case.line is None else f"robot.yaml:{case.line}"
    assert message == f"{where}: {err.problem} ({err.fix})"


def test_base_document_is_valid() -> None:
    topology = parse_topology(BASE, "robot.yaml")
    assert topology.dof_names == ("l1", "l2_1", "l2_2", "l2_3")
    assert topology.actuated_dofs == (0,)
    assert [j.line for j in topology.joints] == [8, 13]
    assert [lk.line for arm in topology.arms for lk in arm.links] == [8, 13]


def test_case_ids_are_unique() -> None:
    assert len({c.id for c in CASES}) == len(CASES)


def test_missing_and_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(TopologyError, match=r"missing\.yaml: no such file \(check the path\)"):
        load_topology(tmp_path / "missing.yaml")
    with pytest.raises(TopologyError, match="cannot read"):
        load_topology(tmp_path)  # a directory
    latin1 = tmp_path / "latin1.yaml"
    latin1.write_bytes("name: mod\xe8le\n".encode("latin-1"))
    with pytest.raises(TopologyError, match="give a UTF-8 YAML file") as info:
        load_topology(latin1)
    assert info.value.line is None and "\n" not in str(info.value)


def test_message_is_one_line_whatever_the_input() -> None:
    with pytest.raises(TopologyError) as info:
        parse_topology('name: m\narms: []\n"we\\nird\\u2028key": 1\n', "a\nb.yaml")
    assert "\n" not in str(info.value) and "\u2028" not in str(info.value)
    assert str(info.value).startswith("a\\nb.yaml:3: unknown key 'we\\nird\\u2028key'")


def test_aliases_that_are_not_cycles_are_fine() -> None:
    text = edit(
        L12="        inertia: &box {ixx: 0.1, iyy: 0.1, izz: 0.1}",
        L18="        mass: 0.5\n        inertia: *box",
    )
    topology = parse_topology(text, "robot.yaml")
    links = topology.arms[0].links
    assert links[0].inertia == links[1].inertia


def test_every_function_and_operator_of_the_docs_evaluates() -> None:
    text = edit(
        L10="        mass: +m * 2 / 2 - 0 + sin(pi/2) ** 2 - cos(0) + tan(0) "
        "+ sqrt(4)/2 - atan2(0, 1) - 1"
    )
    topology = parse_topology(text, "robot.yaml")
    from soagen.model.expressions import evaluate_float

    assert evaluate_float(topology.arms[0].links[0].mass, topology.parameter_defaults) == (
        pytest.approx(1.0)
    )


# --------------------------------------------------------------------------- CLI


def _bad_file(tmp_path: Path) -> Path:
    folder = tmp_path / "input"
    folder.mkdir()
    bad = folder / "bad.yaml"
    bad.write_text(edit(L9=J1.replace("revolute", "hinge")), encoding="utf-8")
    return bad


def test_cli_generate_bad_file_exits_2_and_writes_nothing(tmp_path: Path) -> None:
    bad = _bad_file(tmp_path)
    out = tmp_path / "work" / "model"
    proc = subprocess.run(
        [sys.executable, "-m", "soagen.cli", "generate", str(bad), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"soagen: {bad}:9: ")
    assert "unknown joint type 'hinge'" in lines[0] and "(use one of:" in lines[0]
    assert proc.stdout == ""
    assert not out.exists() and not out.parent.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["input"]


@pytest.mark.parametrize("command", ["generate", "info"])
def test_cli_main_bad_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str
) -> None:
    bad = _bad_file(tmp_path)
    out = tmp_path / "model"
    out.mkdir()
    (out / "keep.txt").write_text("an older model")
    argv = [command, str(bad)] + (["--out", str(out), "--quiet"] if command == "generate" else [])
    assert cli.main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert re.fullmatch(rf"soagen: {re.escape(str(bad))}:9: [^\n]+\)\n", captured.err)
    assert (out / "keep.txt").read_text() == "an older model"  # the old model is untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["input", "model"]


def test_cli_main_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nope.yaml"
    assert cli.main(["info", str(missing)]) == 2
    assert capsys.readouterr().err == f"soagen: {missing}: no such file (check the path)\n"


# --------------------------------------------------------------------------- docs


def _doc_yaml_blocks() -> list[tuple[int, str]]:
    text = DOCS.read_text(encoding="utf-8")
    return [
        (text.count("\n", 0, m.start()) + 2, m.group(1))
        for m in re.finditer(r"^```yaml\n(.*?)^```", text, re.M | re.S)
    ]


def test_docs_have_yaml_examples() -> None:
    assert len(_doc_yaml_blocks()) >= 8


@pytest.mark.parametrize("line, block", _doc_yaml_blocks(), ids=lambda v: str(v)[:12])
def test_docs_yaml_examples_load(line: int, block: str) -> None:
    try:
        topology = parse_topology(block, f"docs/topology.md (block at line {line})")
    except TopologyError as exc:  # pragma: no cover - the message is the failure report
        pytest.fail(str(exc))
    assert isinstance(topology, Topology)


def test_docs_tau_order_example() -> None:
    [block] = [b for _, b in _doc_yaml_blocks() if b.startswith("name: tau_order")]
    topology = parse_topology(block)
    assert topology.dof_names == ("l1", "l2", "r1_1", "r1_2", "r1_3")
    assert [topology.dof_names[i] for i in topology.actuated_dofs] == ["l1", "r1_1", "r1_2", "r1_3"]
    assert "q = (l1, l2, r1_1, r1_2, r1_3) and tau = (tau_l1, tau_r1_1, tau_r1_2, tau_r1_3)" in (
        DOCS.read_text(encoding="utf-8")
    )


def _schema_keys(schema: object) -> set[str]:
    if isinstance(schema, dict):
        keys = set(schema.get("properties", {}))
        for value in schema.values():
            keys |= _schema_keys(value)
        return keys
    if isinstance(schema, list):
        return set().union(*(_schema_keys(v) for v in schema)) if schema else set()
    return set()


def test_docs_name_every_schema_key_and_joint_type() -> None:
    text = DOCS.read_text(encoding="utf-8")
    for key in sorted(_schema_keys(SCHEMA)):
        assert f"`{key}`" in text, f"docs/topology.md does not describe the key {key!r}"
    for kind in ("revolute", "prismatic", "spherical", "fixed"):
        assert f"`{kind}`" in text


def test_docs_error_example_is_real() -> None:
    text = edit(L10="        mas: 1.0")
    with pytest.raises(TopologyError) as info:
        parse_topology(text, "robot.yaml")
    assert f"soagen: {info.value}" in DOCS.read_text(encoding="utf-8").replace("\n", " ")


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_examples_load(path: Path) -> None:
    assert load_topology(path).nv > 0


def test_schema_is_valid_and_printed_by_the_cli(capsys: pytest.CaptureFixture[str]) -> None:
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    assert cli.main(["schema"]) == 0
    assert json.loads(capsys.readouterr().out) == SCHEMA


DOC_MESSAGES = [
    edit(L9=J1.replace("revolute", "hinge")),
    edit(L9=J1.replace("[0, 0, 1]", "[0, 0, 0]")),
    edit(L18="        mass: -0.5"),
    edit(L12="        inertia: {ixx: 0.1, iyy: 0.1, izz: 0.5}"),
    edit(L11="        com: [0, 0, len]"),
    edit(L10="        mass: m/(l - 0.5)"),
    edit(L16="          stiffness: [1, 2]"),
    edit(L13="      - name: l1"),
    edit(L12="        inertia: {ixx: 0.1, iyy: 0.1, izz: 0.1"),
]


@pytest.mark.parametrize("text", DOC_MESSAGES, ids=range(len(DOC_MESSAGES)))
def test_docs_typical_messages_are_real(text: str) -> None:
    with pytest.raises(TopologyError) as info:
        parse_topology(text, "robot.yaml")
    assert f"\n{info.value}\n" in DOCS.read_text(encoding="utf-8")


ROLLING = """name: cart
arms:
  - name: left
    base: {rolling: {radius: 0.25}}
    links:
      - name: wheel_left
        joint: {type: spherical, sequence: zxy}
        mass: 2.0
        inertia: {ixx: 0.03, iyy: 0.06, izz: 0.03}
      - {name: hub_left, joint: {type: revolute, axis: [0, -1, 0], actuated: true}, mass: 0}
  - name: right
    base: {rolling: {radius: 0.25}}
    links:
      - name: wheel_right
        joint: {type: spherical, sequence: zxy}
        mass: 2.0
        inertia: {ixx: 0.03, iyy: 0.06, izz: 0.03}
      - {name: hub_right, joint: {type: revolute, axis: [0, -1, 0], actuated: true}, mass: 0}
loads:
  - name: body
    mass: 8.0
    inertia: {ixx: 0.4, iyy: 0.3, izz: 0.25}
    grasps:
      - {arm: left, position: [0, 0.3, 0], share: 0.5}
      - {arm: right, position: [0, -0.3, 0], share: 0.5}
"""


def test_rolling_document_is_valid() -> None:
    topology = parse_topology(ROLLING, "cart.yaml")
    assert topology.contact_names == ("left_contact_x", "left_contact_y", "right_contact_x",
                                      "right_contact_y")  # fmt: skip
    assert topology.state_names[:3] == ("wheel_left_heading", "wheel_left_camber",
                                        "wheel_left_spin")  # fmt: skip
    assert topology.position_names[-4:] == topology.contact_names
    assert [g.share for g in topology.loads[0].grasps] == [0.5, 0.5]


# fmt: off
ROLLING_CASES = [
    ("rolling base with a position", ("base: {rolling: {radius: 0.25}}",
     "base: {rolling: {radius: 0.25}, position: [0, 0, 0]}"), 4,
     "a rolling base takes no position", "the contact's (x, y) are states"),
    ("wheel not spherical", ("joint: {type: spherical, sequence: zxy}",
     "joint: {type: revolute, axis: [0, 1, 0]}"), 7,
     "needs a spherical joint with sequence zxy", "type: spherical, sequence: zxy"),
    ("wheel sequence zyx", ("sequence: zxy}", "sequence: zyx}"), 7,
     "not spherical zyx", "sequence: zxy"),
    ("wheel with an offset",
     ("        mass: 2.0\n", "        mass: 2.0\n        offset: [0, 0, 0.25]\n"), 9,
     "takes no offset: its frame is the wheel centre", "remove offset"),
    ("actuated rolling contact", ("joint: {type: spherical, sequence: zxy}",
     "joint: {type: spherical, sequence: zxy, actuated: true}"), 7,
     "takes no actuated", "drive the wheel through the joint after it"),
    ("zero radius", ("rolling: {radius: 0.25}", "rolling: {radius: 0}"), 4,
     "a wheel radius must be positive", "give radius > 0"),
    ("shares not adding up",
     ("share: 0.5}\n      - {arm: right", "share: 0.7}\n      - {arm: right"), 23,
     "the shares of 'body' add up to 1.2", "add up to 1"),
    ("share on a ball grasp", ("position: [0, -0.3, 0], share: 0.5",
     "position: [0, -0.3, 0], type: ball, share: 0.5"), 25,
     "share 0.5 on a ball grasp", "only rigid grasps carry inertia"),
]
# fmt: on


@pytest.mark.parametrize("case", ROLLING_CASES, ids=[c[0] for c in ROLLING_CASES])
def test_rolling_and_share_errors(case: tuple) -> None:  # type: ignore[type-arg]
    _, (old, new), line, problem, fix = case
    assert old in ROLLING
    with pytest.raises(TopologyError) as info:
        parse_topology(ROLLING.replace(old, new, 1), "cart.yaml")
    err = info.value
    assert "\n" not in str(err), str(err)
    assert problem in err.problem and fix in err.fix, str(err)
    assert err.line == line, str(err)


TIRE = """name: corner
parameters:
  bump: 0.02
arms:
  - name: corner
    base: {rolling: {radius: 0.3, tire: tire_z, terrain: "bump*sin(x) + 0.01*y", resistance: 0.015}}
    links:
      - {name: tire_x, joint: {type: prismatic, axis: [1, 0, 0], stiffness: 1.0e5}, mass: 0}
      - {name: tire_z, joint: {type: prismatic, axis: [0, 0, 1], stiffness: 2.0e5}, mass: 0}
      - name: wheel
        joint: {type: spherical, sequence: zxy}
        mass: 15
        inertia: {ixx: 0.45, iyy: 0.8, izz: 0.45}
      - {name: hub, joint: {type: revolute, axis: [0, -1, 0], actuated: true}, mass: 1}
"""


def test_tire_document_is_valid() -> None:
    rolling = parse_topology(TIRE, "corner.yaml").arms[0].rolling
    assert rolling is not None and rolling.wheel == 2 and rolling.tire == "tire_z"
    assert rolling.terrain is not None and rolling.terrain.names == {"bump", "x", "y"}


# fmt: off
TIRE_CASES = [
    ("tire after the wheel", ("tire: tire_z,", "tire: hub,"), 6,
     "rolling.tire 'hub' is not a prismatic joint before the wheel 'wheel'",
     "name one of: tire_x, tire_z"),
    ("tire not vertical", ("tire: tire_z,", "tire: tire_x,"), 6,
     "the tire joint 'tire_x' must slide along world z", "axis: [0, 0, 1]"),
    ("terrain without a tire", ("tire: tire_z, ", ""), 6,
     "rolling.terrain acts through the tire's normal spring", "name the vertical tire joint"),
    ("tire link with an offset", ("axis: [1, 0, 0], stiffness: 1.0e5}, mass: 0}",
     "axis: [1, 0, 0], stiffness: 1.0e5}, mass: 0, offset: [0, 0, 0.1]}"), 8,
     "the tire link 'tire_x' before a rolling wheel takes no offset", "remove offset"),
    ("terrain with an unknown name", ("0.01*y", "0.01*z"), 6,
     "unknown name 'z'", "use a parameter (defined are: bump) or x, y"),
    ("parameter named x", ("  bump: 0.02\n", "  bump: 0.02\n  x: 1.0\n"), 7,
     "parameter 'x' clashes with the terrain's contact coordinate", "rename the parameter"),
    ("negative resistance", ("resistance: 0.015", "resistance: -0.1"), 6,
     "a rolling-resistance coefficient must be >= 0", "give resistance >= 0"),
    ("zero smoothing speed", ("resistance: 0.015", "resistance: 0.015, resistance_speed: 0"), 6,
     "the rolling-resistance smoothing speed must be positive", "resistance_speed > 0"),
    ("no wheel", ("joint: {type: spherical, sequence: zxy}",
     "joint: {type: prismatic, axis: [0, 1, 0]}"), 14,
     "the wheel 'hub' of a rolling base needs a spherical joint", "sequence: zxy"),
]
# fmt: on


@pytest.mark.parametrize("case", TIRE_CASES, ids=[c[0] for c in TIRE_CASES])
def test_tire_and_terrain_errors(case: tuple) -> None:  # type: ignore[type-arg]
    _, (old, new), line, problem, fix = case
    assert old in TIRE
    with pytest.raises(TopologyError) as info:
        parse_topology(TIRE.replace(old, new, 1), "corner.yaml")
    err = info.value
    assert "\n" not in str(err), str(err)
    assert problem in err.problem and fix in err.fix, str(err)
    assert err.line == line, str(err)


def test_a_rolling_arm_of_tire_links_only_has_no_wheel() -> None:
    text = """name: no_wheel
arms:
  - name: corner
    base: {rolling: {radius: 0.3}}
    links:
      - {name: tire_z, joint: {type: prismatic, axis: [0, 0, 1]}, mass: 1}
"""
    with pytest.raises(TopologyError) as info:
        parse_topology(text, "no_wheel.yaml")
    assert "a rolling arm needs a wheel" in info.value.problem and info.value.line == 5


@pytest.mark.parametrize(
    ("text", "value"),
    [("-.00227", -0.00227), ("1e-3", 1e-3), ("+.5", 0.5), ("2.", 2.0), ("1E+2", 100.0),
     ("-1_000.5", -1000.5), (".5e-1", 0.05)],
)  # fmt: skip
def test_yaml_12_floats_are_numbers(text: str, value: float) -> None:
    """YAML 1.2 floats PyYAML's 1.1 resolver reads as strings ('-.00227', '1e-3')."""
    topology = parse_topology(BASE.replace("  l: 0.5", f"  l: 0.5\n  c: {text}"))
    assert topology.parameter_defaults["c"] == value
    mass = parse_topology(BASE.replace("mass: 0.5", f"mass: {text.lstrip('-')}"))
    assert mass.arms[0].links[1].mass == abs(value)


def test_the_first_structure_error_in_line_order_is_reported() -> None:
    """Two schema errors: the report names the earlier line, whichever is 'best'."""
    text = BASE.replace("  l: 0.5", "  l: [1]").replace("mass: 0.5", "mass: {a: 1}")
    with pytest.raises(TopologyError) as info:
        parse_topology(text, "f.yaml")
    assert info.value.line == 4, str(info.value)
    text = BASE.replace("axis: [0, 0, 1]", "axis: [0, 0]").replace("mass: 0.5", "mass: [1]")
    with pytest.raises(TopologyError) as info:
        parse_topology(text, "f.yaml")
    assert info.value.line == 9, str(info.value)


def test_a_model_name_too_long_for_file_names_is_a_located_error() -> None:
    """101 characters: refused where the name is written, for every command alike."""
    text = (ROOT / "examples" / "double_pendulum.yaml").read_text()
    line = text.splitlines().index("name: double_pendulum") + 1
    with pytest.raises(TopologyError) as info:
        parse_topology(text.replace("name: double_pendulum", "name: " + "n" * 101), "p.yaml")
    assert info.value.line == line and "101 characters is too long" in info.value.problem
    assert parse_topology(text.replace("name: double_pendulum", "name: " + "n" * 100), "p.yaml")
