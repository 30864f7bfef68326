"""Splitting large functions into C pieces (soagen.codegen.split): the same numbers, to the bit."""

from __future__ import annotations

import json
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from soagen.cli import main
from soagen.codegen.build import build_model, operation_count
from soagen.codegen.split import separate_input, split_function
from soagen.model.parse import load_topology, parse_topology
from soagen.pipeline import generate
from soagen.runtime.model import FastFunction, compile_fast_library, load_model
from tests.conftest import EXAMPLES

BOUNCER = """
name: bouncer
description: a unilateral tire spring and a damped hinge, for if_else and fmax in the pieces
parameters:
  k: 2.0e4
arms:
  - name: leg
    links:
      - {name: foot, joint: {type: prismatic, axis: [0, 0, 1], stiffness: k, damping: 30,
         unilateral: true, rest: 0.1}, mass: 1.5}
      - {name: shank, joint: {type: revolute, axis: [0, 1, 0], stiffness: 5, damping: 0.2,
         actuated: true}, offset: [0, 0, 0.4], mass: 2.0, com: [0.1, 0, 0.2],
         inertia: {ixx: 0.03, iyy: 0.04, izz: 0.01}}
"""


def _random_arguments(f: ca.Function, rng: np.random.Generator) -> list[np.ndarray]:
    return [rng.normal(size=f.nnz_in(i)) for i in range(f.n_in())]


@pytest.mark.parametrize(
    ("source", "piece"),
    [("two_arms_box.yaml", 1500), ("two_wheeled_cart.yaml", 1000), (BOUNCER, 40)],
    ids=["two_arms_box", "two_wheeled_cart", "bouncer"],
)
def test_pieces_reproduce_every_function_bit_for_bit(source: str, piece: int) -> None:
    topology = (
        parse_topology(source, "bouncer.yaml")
        if source == BOUNCER
        else load_topology(EXAMPLES / source)
    )
    rng = np.random.default_rng(3)
    split_any = False
    for name, f in build_model(topology).functions.items():
        s = split_function(f, piece)
        if s is f:
            continue
        split_any = True
        pieces = [g for g in s.find_functions(-1) if g.is_a("SXFunction")]
        assert len(pieces) >= 2, name
        assert operation_count(s) >= operation_count(f)
        assert s.name_in() == f.name_in() and s.name_out() == f.name_out()
        for i in range(f.n_out()):
            assert s.sparsity_out(i) == f.sparsity_out(i), (name, i)
        for _ in range(3):
            args = _random_arguments(f, rng)
            for a, b in zip(f(*args) if f.n_out() > 1 else [f(*args)],
                            s(*args) if s.n_out() > 1 else [s(*args)], strict=True):  # fmt: skip
                np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=name)
    assert split_any


def test_small_and_non_sx_functions_are_left_alone() -> None:
    x = ca.SX.sym("x", 3)
    f = ca.Function("f", [x], [ca.sin(x) * x[0]])
    assert split_function(f, 100) is f
    m = ca.MX.sym("m", 2)
    g = ca.Function("g", [m], [m * 2])
    assert split_function(g, 1) is g


def test_generated_split_model_compiles_and_matches(tmp_path: Path) -> None:
    """A model generated with split_above: C pieces, same fd as the unsplit functions."""
    out = tmp_path / "box"
    generate(EXAMPLES / "two_arms_box.yaml", out, split_above=2000)
    info = json.loads((out / "model.json").read_text(encoding="utf-8"))
    assert info["split_above"] == 2000
    assert "reactions_piece1" in (out / "two_arms_box.c").read_text(encoding="utf-8")
    model = load_model(out)
    whole = build_model(load_topology(EXAMPLES / "two_arms_box.yaml")).functions["fd"]
    fd = FastFunction(compile_fast_library(out, tmp_path / "libbox.so"), model.functions["fd"])
    rng = np.random.default_rng(5)
    p = np.array(model.parameter_defaults)
    for _ in range(5):
        q, qd, tau = rng.normal(size=(3, 12))
        expected = whole(q, qd, tau, p).full().ravel()
        np.testing.assert_array_equal(model.functions["fd"](q, qd, tau, p).full().ravel(), expected)
        np.testing.assert_allclose(fd(q, qd, tau, p)[0], expected, rtol=1e-14, atol=1e-14)


def test_cli_refuses_a_tiny_piece_size(capsys) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit) as stop:
        main(["generate", str(EXAMPLES / "double_pendulum.yaml"), "--split-above", "10"])
    assert stop.value.code == 2
    assert "give 0 (never split) or at least 1000" in capsys.readouterr().err


def test_head_and_tail_reproduce_a_reverse_sweep_bit_for_bit() -> None:
    """separate_input: tail(inputs, head(inputs)) = f to the bit, for any seed.

    The head does not read the seed; the tail holds only the seed's share of the operations.
    """
    topology = parse_topology(BOUNCER, "bouncer.yaml")
    fd = build_model(topology).functions["fd"].expand()
    q, qd, tau, p = (ca.SX.sym(fd.name_in(i), fd.sparsity_in(i)) for i in range(4))
    qdd = fd(q, qd, tau, p)
    seed = ca.SX.sym("seed", qdd.shape[0])
    sweep = ca.jtimes(qdd, ca.vertcat(q, qd), seed, True)  # one reverse sweep
    f = ca.Function("f", [q, qd, tau, p, seed], [qdd, sweep])
    head, tail = separate_input(f, 4)
    assert head.name() == "f_head" and tail.name() == "f_tail"
    assert tail.name_out() == ["o0", "o1"] and tail.name_in()[-1] == "tape"
    assert 0 < tail.n_instructions() < f.n_instructions()
    rng = np.random.default_rng(5)
    for _ in range(3):
        args = _random_arguments(f, rng)
        tape = head(*args)
        other_seed = [*args[:4], rng.normal(size=args[4].size)]
        np.testing.assert_array_equal(np.asarray(head(*other_seed)), np.asarray(tape))
        for a, b in zip(f(*args), tail(*args, tape), strict=True):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    wrong = np.asarray(tail(*args, 1.001 * np.asarray(tape))[1])  # a perturbed tape is seen
    assert np.max(np.abs(wrong - np.asarray(f(*args)[1]))) > 0


def test_only_sx_functions_without_calls_are_separated() -> None:
    m, n = ca.MX.sym("m", 2), ca.MX.sym("n", 2)
    with pytest.raises(ValueError, match="only an SX function"):
        separate_input(ca.Function("g", [m, n], [m * n]), 1)
