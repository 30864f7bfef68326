"""A rolling base's tire law (rolling.law): each bad value is one located line.

The base file is the slip_corner example of docs/topology.md ("Tire laws"); every case
changes one line and expects ``file:line: problem (fix)`` at that line.
"""

from __future__ import annotations

import pytest

from soagen.model.parse import parse_topology
from soagen.model.topology import TopologyError

BASE = (
    """\
name: slip_corner
parameters:
  mu: {value: 0.9}
arms:
  - name: corner
    base:
      rolling:
        radius: 0.3
        tire: tire_z
        law: {type: magic_formula, springs: [tire_x, tire_y], mu: mu, C_x: 1.65,
              C_y: 1.3, K_x: 30, K_y: 12, load_floor: 100, speed_floor: 0.1}
    links:
      - {name: tire_x, mass: 0, joint: {type: prismatic, axis: [1, 0, 0], k: 1.5e5, c: 1000}}
      - {name: tire_y, mass: 0, joint: {type: prismatic, axis: [0, 1, 0], k: 1.5e5, c: 1000}}
      - {name: tire_z, mass: 0, joint: {type: prismatic, axis: [0, 0, 1], k: 2.0e5, c: 200, u: 1}}
      - name: wheel
        joint: {type: spherical, sequence: zxy}
        mass: 15
        inertia: {ixx: 0.45, iyy: 0.8, izz: 0.45}
""".replace("k: ", "stiffness: ")
    .replace("c: ", "damping: ")
    .replace("u: 1", "unilateral: true")
)
LAW = "        law: {type: magic_formula, springs: [tire_x, tire_y], mu: mu, C_x: 1.65,"
LAW2 = "              C_y: 1.3, K_x: 30, K_y: 12, load_floor: 100, speed_floor: 0.1}"
TIRE_X = next(line for line in BASE.splitlines() if "name: tire_x" in line)
TIRE_Z = next(line for line in BASE.splitlines() if "name: tire_z" in line)


def edit(old: str, new: str) -> str:
    assert old in BASE
    return BASE.replace(old, new, 1)


def test_the_base_file_loads_with_its_law() -> None:
    topology = parse_topology(BASE, "corner.yaml")
    [arm] = topology.slip_arms
    assert arm.rolling is not None and arm.rolling.law is not None
    assert arm.rolling.law.springs == ("tire_x", "tire_y")
    assert topology.slip_springs == frozenset({"tire_x", "tire_y"})


def test_no_slip_is_the_default_and_can_be_named() -> None:
    lines = BASE.splitlines(keepends=True)
    without = "".join(line for line in lines if line not in (LAW + "\n", LAW2 + "\n"))
    assert parse_topology(without).slip_arms == ()
    named = edit(LAW + "\n" + LAW2, "        law: {type: no_slip}")
    assert parse_topology(named).slip_arms == ()


CASES = [
    (LAW, LAW.replace("mu: mu", "mu: 0"), 10, "law.mu is 0"),
    (LAW, LAW.replace("C_x: 1.65", "C_x: 2.5"), 10, "law.C_x is 2.5"),
    (LAW2, LAW2.replace("C_y: 1.3", "C_y: -1"), 11, "law.C_y is -1"),
    (LAW2, LAW2.replace("K_y: 12", "K_y: 0"), 11, "law.K_y is 0"),
    (LAW2, LAW2.replace("load_floor: 100", "load_floor: -5"), 11, "law.load_floor is -5"),
    (LAW2, LAW2.replace("speed_floor: 0.1", "speed_floor: 0"), 11, "law.speed_floor is 0"),
    (LAW2, LAW2.replace(" load_floor: 100,", ""), 10, "needs load_floor"),
    (LAW, LAW.replace("[tire_x, tire_y]", "[tire_x, tire_z]"), 10, "is not a horizontal tire"),
    (LAW, LAW.replace("[tire_x, tire_y]", "[tire_x, wheel]"), 10, "is not a horizontal tire"),
    (LAW, LAW.replace("[tire_x, tire_y]", "[tire_x, tire_x]"), 10, "orthogonal axes"),
    (LAW, LAW.replace("mu: mu", "mu: nu"), 10, "unknown parameter 'nu'"),
    (LAW, LAW.replace("magic_formula", "brush"), 10, "brush"),
    (TIRE_X, TIRE_X.replace("stiffness: 1.5e5", "stiffness: 1.4e5"), 14, "different stiffness"),
    (TIRE_X, TIRE_X.replace("damping: 1000", "damping: 900"), 14, "different damping"),
    (TIRE_X, TIRE_X.replace("[1, 0, 0]", "[0, 1, 0]"), 10, "orthogonal axes"),
    (TIRE_X, TIRE_X.replace("[1, 0, 0]", "[1, 0, 1]"), 10, "slide horizontally"),
    (TIRE_X, TIRE_X.replace("damping: 1000}", "damping: 1000, rest: 0.01}"), 13, "rest"),
    (TIRE_Z, TIRE_Z.replace(", unilateral: true", ""), 9, "must be unilateral"),
    ("        tire: tire_z\n", "", 9, "needs the tire's normal force"),
]


@pytest.mark.parametrize("old, new, line, problem", CASES, ids=[c[3] for c in CASES])
def test_bad_tire_law_values_are_one_located_line(
    old: str, new: str, line: int, problem: str
) -> None:
    with pytest.raises(TopologyError) as info:
        parse_topology(edit(old, new), "corner.yaml")
    message = str(info.value)
    assert "\n" not in message and message.endswith(")")
    assert problem in message, message
    assert message.startswith(f"corner.yaml:{line}:"), message
