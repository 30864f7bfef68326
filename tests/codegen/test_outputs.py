"""Derived outputs (topology key ``outputs``): the generated function ``outputs``."""

from __future__ import annotations

import numpy as np
import pytest

from soagen.model.parse import parse_topology
from soagen.model.topology import TopologyError
from soagen.pipeline import build_checked

PENDULUM = """name: pendulum_with_outputs
parameters:
  l: {value: 1.5, unit: m}
arms:
  - name: arm
    links:
      - {name: rod, joint: {type: revolute, axis: [0, 1, 0]}, mass: 1.0, com: [0, 0, -1],
         inertia: {ixx: 0.01, iyy: 0.01, izz: 0.001}}
outputs:
  bob_x: "l*sin(rod)"
  bob_speed: "l*sqrt(rod_d**2)"
"""


def test_outputs_evaluate_their_expressions() -> None:
    built = build_checked(parse_topology(PENDULUM, "p.yaml"))
    f = built.functions["outputs"]
    for q, qd, l_ in [(0.3, -2.0, 1.5), (-1.2, 0.5, 0.7)]:
        y = np.asarray(f([q], [qd], [], [l_])).ravel()
        np.testing.assert_allclose(y, [l_ * np.sin(q), l_ * abs(qd)], rtol=1e-15)


def test_a_model_without_outputs_has_no_outputs_function() -> None:
    text = PENDULUM[: PENDULUM.index("outputs:")]
    assert "outputs" not in build_checked(parse_topology(text, "p.yaml")).functions


def test_contact_forces_are_only_known_on_rolling_bases() -> None:
    with pytest.raises(TopologyError) as info:
        parse_topology(PENDULUM.replace("l*sin(rod)", "arm_normal"), "p.yaml")
    assert "unknown name 'arm_normal'" in info.value.problem and info.value.line == 10


def test_if_positive_and_nan_give_an_output_undefined_where_its_denominator_vanishes() -> None:
    text = PENDULUM.replace(
        'bob_speed: "l*sqrt(rod_d**2)"', 'inverse: "if_positive(rod, 1/rod, nan)"'
    )
    built = build_checked(parse_topology(text, "p.yaml"))
    f = built.functions["outputs"]
    y = [np.asarray(f([q], [0.0], [], [1.5])).ravel()[1] for q in (0.5, 0.0, -0.5)]
    assert y[0] == 2.0 and np.isnan(y[1]) and np.isnan(y[2])


def test_nan_is_no_parameter_value() -> None:
    with pytest.raises(TopologyError) as info:
        parse_topology(PENDULUM.replace("com: [0, 0, -1]", "com: [0, 0, nan]"), "p.yaml")
    assert "evaluates to nan" in info.value.problem and info.value.line == 7
