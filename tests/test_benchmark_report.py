"""The benchmark suite's report (benchmarks/run.py): targets judged right, template renders.

No timing here: the figures are made up, to check the verdicts and the rendering.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))

import peers  # noqa: E402
import run  # noqa: E402
import scaling  # noqa: E402
import vehicle  # noqa: E402


def _system(name: str, c_ns: float, peer_ns: float | None) -> peers.SystemRun:
    closed = name != "seven_link_arm"
    pin = "constraintDynamics" if closed else "aba"
    rows = [
        ("generated C, C loop, gcc -O2", c_ns),
        ("generated C from Python (FastFunction.call)", c_ns + 500),
        (f"soagen numerical solution (numpy {'KKT' if closed else 'tree'})", 1e6),
        (f"Pinocchio pinocchio::{pin}, C++ loop -O2", peer_ns),
        ("MuJoCo mj_forward (MJCF; welds are soft), from Python", peer_ns),
    ]
    if name == "two_wheeled_cart":
        rows.append(("sympy Kane, lambdified (derivation 1.5 s), from Python", 4e4))
    return peers.SystemRun(
        name, 12, 6, 9000, c_ns / 1.5, 0.4, 170, {"-O1": 1.0, "-O2": 2.0, "-O3": 2.1}, rows, None
    )


def _runs(closed_peer_ns: float) -> list[peers.SystemRun]:
    return [
        _system("seven_link_arm", 300.0, 2000.0),
        _system("two_arms_box", 1000.0, closed_peer_ns),
        _system("three_arms_load", 1000.0, closed_peer_ns),
        _system("two_wheeled_cart", 800.0, None),
    ]


def _vehicle(split: int) -> vehicle.VehicleRun:
    dof = {"joints": 36, "pseudo": 8, "independent": 15}
    rows = [("generated C, C loop, gcc -O2", 1e4), ("CasADi virtual machine", 2e5)]
    return vehicle.VehicleRun(
        split, dof, 80, 2.5, 120, {"-O1": 30.0, "-O2": 40.0}, 3_000_000, {"fd": 1, "ode": 2}, rows
    )


@pytest.mark.parametrize(("peer_ns", "verdict"), [(4000.0, "**not met**"), (6000.0, "met")])
def test_the_closed_chain_target_is_met_at_0_2x_and_not_above(peer_ns: float, verdict: str) -> None:
    rows = run.targets(_runs(peer_ns), [_vehicle(0), _vehicle(12000)])
    pinocchio, mujoco = rows[0], rows[1]
    assert pinocchio[2] == verdict and mujoco[2] == verdict
    assert pinocchio[1] == " / ".join([f"{1000 / peer_ns:.2f}x"] * 2)
    binding = next(r for r in rows if r[0].startswith("Python binding"))
    assert binding[1].split(" / ") == ["0.50 us"] * 4 and binding[2] == "met"


def test_tree_and_closed_chain_peers_share_a_row() -> None:
    table = run.peer_table(_runs(5000.0))
    labels = [row[0] for row in table]
    assert "pinocchio::aba / pinocchio::constraintDynamics, C++ loop -O2" in " ".join(labels)
    assert "soagen numerical solution (numpy)" in labels
    assert table[0][1:] == ["**0.3 us**", "**1 us**", "**1 us**", "**0.8 us**"]
    kane = next(row for row in table if row[0].startswith("sympy Kane"))
    assert kane[1:] == ["n/a", "n/a", "n/a", "50x"]


def test_the_report_renders_every_section(tmp_path: Path) -> None:
    family = scaling.Family("N-link chain", [4, 8], dof=[4, 8])
    for key in scaling.COLUMNS:
        family.values[key] = [100.0, 210.0]
    runs, cars = _runs(5000.0), [_vehicle(0), _vehicle(12000)]
    text = run.render(
        {
            "machine": run.machine(),
            "quick": False,
            "throughput": 7.5,
            "pin_built": True,
            "systems": runs,
            "peer_table": run.peer_table(runs),
            "targets": run.targets(runs, cars),
            "cars": cars,
            "split": 12000,
            "families": [family],
            "scaling_tables": scaling.markdown([family]),
            "plot": "benchmarks_scaling.png",
            "measured_apart": run.measured_apart(runs),
        }
    )
    for heading in ("## Against the performance targets", "## Forward dynamics against the peers",
                    "## The four-wheel vehicle", "## Scaling"):  # fmt: skip
        assert heading in text
    assert "took 1.5 s to derive" in text
    assert "| 8 | 8 | 210 |" in text  # the scaling table, ops as integers
    assert "Exponents (two largest): fd ops 1.07" in text
    assert "Measured apart" not in text  # every system from the one run


def test_a_system_measured_apart_is_named_with_its_run() -> None:
    """run.py --systems: the document says which columns come from which run."""
    runs = _runs(5000.0)
    assert run.measured_apart(runs) == ""
    runs[1].measured = "2026-12-17 09:43 UTC, commit abc1234"
    note = run.measured_apart(runs)
    assert note.startswith("\nMeasured apart") and note.endswith("\n")
    assert f"- {runs[1].name}: 2026-12-17 09:43 UTC, commit abc1234" in note


def test_saved_figures_render_the_same_report(tmp_path: Path) -> None:
    """--render rebuilds the document from docs/benchmarks.json without measuring."""
    family = scaling.Family("two N-link arms holding a load", [4, 8], dof=[8, 16])
    for key in scaling.COLUMNS:
        family.values[key] = [700.0, 1800.0]
    m = run.Measurements(run.machine(), False, 7.5, True, _runs(5000.0),
                         [_vehicle(0), _vehicle(12000)], [family])  # fmt: skip
    first = run.write_report(m, tmp_path / "benchmarks.md")
    text = (tmp_path / "benchmarks.md").read_text(encoding="utf-8")
    m.save(tmp_path / "benchmarks.json")
    run.write_report(run.Measurements.load(tmp_path / "benchmarks.json"), tmp_path / "again.md")
    assert (tmp_path / "again.md").read_text(encoding="utf-8") == text
    assert first.exists()
