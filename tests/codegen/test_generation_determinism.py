"""Generation is decided by the topology, never by round-off.

Every choice made from floating-point numbers at generation time (the closure's
independent rows, the dependent/independent partition, the self-stress basis, the numbers
written to model.json) must come out the same when those numbers move by round-off, as
they do between machines (another BLAS, another assembled pose in the last bits). Here the
analysis' consistent poses are perturbed at 1e-12 and every closed-chain example must still
regenerate byte-identically to its committed folder; and the greedy pivoting must break
exact ties by topology order whatever the perturbation.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import soagen.codegen.reactions
from soagen.dynamics.analysis import _column_pivots, choose_partition, independent_rows
from soagen.pipeline import generate
from tests.codegen.test_generated_is_fresh import backend_of, tree_diff
from tests.conftest import EXAMPLES, GENERATED

PERTURBATION = 1e-12
"""Relative size of the round-off imitated here (measured machine-to-machine: ~1e-15)."""

CLOSED = sorted(
    t
    for t in EXAMPLES.glob("*.yaml")
    if json.loads((GENERATED / t.stem / "model.json").read_text())["closure"] is not None
)


def perturbed(assembler: Callable, seed: int) -> Callable:  # type: ignore[type-arg]
    """``assembler`` whose assembled poses are moved by PERTURBATION (random, seeded)."""
    rng = np.random.default_rng(seed)

    def make(*args: object) -> Callable[[np.ndarray], np.ndarray]:
        assemble = assembler(*args)

        def assemble_perturbed(q0: np.ndarray) -> np.ndarray:
            q = assemble(q0)
            return q + PERTURBATION * np.maximum(1.0, np.abs(q)) * rng.uniform(-1, 1, q.shape)

        return assemble_perturbed

    return make


def test_some_examples_are_closed_chains() -> None:
    assert len(CLOSED) >= 6  # the perturbation test below must cover them


@pytest.mark.parametrize("topology", CLOSED, ids=[t.stem for t in CLOSED])
def test_perturbed_poses_give_the_same_bytes(
    topology: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    reactions = soagen.codegen.reactions  # where the closure's assembler is made
    monkeypatch.setattr(reactions, "assembler", perturbed(reactions.assembler, 7))
    fresh = tmp_path / topology.stem
    generate(topology, fresh, backend=backend_of(topology.stem))
    diff = tree_diff(GENERATED / topology.stem, fresh)
    assert not diff, f"round-off at {PERTURBATION:.0e} changed the generated files:\n{diff}"


def symmetric_rows() -> np.ndarray:
    """A 2 x 4 constraint matrix of two mirrored wheels: columns 0/2 and 1/3 tie exactly."""
    return np.array([[1.0, 0.5, 1.0, 0.5], [0.3, -2.0, -0.3, 2.0]])


@pytest.mark.parametrize("seed", range(20))
def test_column_ties_go_to_topology_order(seed: int) -> None:
    G = symmetric_rows()
    noise = np.random.default_rng(seed).uniform(-1, 1, G.shape) * 1e-13
    assert _column_pivots(G + noise, 2) == _column_pivots(G, 2) == [1, 0]
    part = choose_partition(G + noise, ("a", "b", "c", "d"))
    assert (part.dependent, part.independent) == ((0, 1), (2, 3))


@pytest.mark.parametrize("seed", range(20))
def test_row_ties_go_to_topology_order(seed: int) -> None:
    G = np.vstack([symmetric_rows(), symmetric_rows()[::-1]])  # rows 0/3 and 1/2 repeat
    noise = np.random.default_rng(seed).uniform(-1, 1, G.shape) * 1e-13
    assert independent_rows(G + noise) == independent_rows(G) == [0, 1]


def test_a_genuine_difference_is_not_a_tie() -> None:
    G = symmetric_rows()
    G[:, 3] *= 1.0 + 1e-5  # column 3 is 1e-5 longer than its mirror, column 1: no tie
    assert _column_pivots(G, 2)[0] == 3
