"""Dependent-joint elimination (paper 001 eqs. 16-21) and simulation on the manifold."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from soagen.cli import main
from soagen.model.parse import load_topology, parse_topology
from soagen.model.topology import TopologyError
from soagen.pipeline import generate
from soagen.reference.numeric_closure import ClosedChainNumeric
from soagen.runtime.integrate import simulate
from soagen.runtime.model import GeneratedModel, load_model
from tests.checks import energy_drift, largest
from tests.conftest import EXAMPLES
from tests.test_closed_chains import CLOSED, consistent_states, model


@pytest.mark.parametrize("name", CLOSED)
def test_independent_state_space_reproduces_the_full_model(name: str) -> None:
    """ode_ind at x_ind = [q; qd_ind]: qd = N qd_ind, G N = 0, qdd_ind as the full fd."""
    topology, built = model(name)
    F, p = built.functions, [par.default for par in topology.parameters]
    assert built.partition is not None
    ind, n = list(built.partition.independent), len(topology.state_dofs)
    for q, qd, tau in consistent_states(topology, seed=21, n=3):
        N = F["velocity_map"](q, p).full()
        G = F["closure"](q, p)[1].full()
        assert np.abs(G @ N).max() < 1e-12
        xdot = F["ode_ind"](np.concatenate([q, qd[ind]]), tau, p).full().ravel()
        # refined symbolic QR of E_dep (cond up to 231 here): 6.9e-13 reached
        np.testing.assert_allclose(xdot[:n], qd, rtol=1e-11, atol=1e-11)
        qdd = F["fd"](q, qd, tau, p).full().ravel()
        scale = max(1.0, float(np.abs(qdd).max()))
        np.testing.assert_allclose(xdot[n:], qdd[ind], rtol=1e-10, atol=1e-10 * scale)


def with_independent(name: str, independent: list[str]) -> str:
    data = yaml.safe_load((EXAMPLES / f"{name}.yaml").read_text())
    data["independent"] = independent
    return yaml.safe_dump(data, sort_keys=False)


def test_requested_partition_is_used(tmp_path: Path) -> None:
    src = tmp_path / "five_bar.yaml"
    src.write_text(with_independent("five_bar", ["left_upper", "right_upper"]))
    generate(src, tmp_path / "out")
    info = load_model(tmp_path / "out").info
    assert info["partition"]["independent"] == ["left_upper", "right_upper"]


@pytest.mark.parametrize(
    ("independent", "message"),
    [
        (["left_upper"], "has 2 independent DOF, but 1 independent coordinates are listed"),
        (["left_upper", "nope"], "'nope' is not a joint coordinate"),
    ],
)
def test_bad_partitions_are_user_errors(tmp_path: Path, independent, message, capsys) -> None:  # type: ignore[no-untyped-def]
    src = tmp_path / "five_bar.yaml"
    src.write_text(with_independent("five_bar", independent))
    assert main(["generate", str(src), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_singular_E_dep_names_the_joint_to_swap() -> None:
    """A joint outside every loop has a zero column in G: it cannot be dependent."""
    from soagen.codegen.build import build_model
    from soagen.dynamics.analysis import ClosureError

    data = yaml.safe_load(with_independent("five_bar", ["left_upper", "right_upper", "pin"]))
    data["arms"].append(
        {
            "name": "free",
            "links": [
                {
                    "name": "swing",
                    "joint": {"type": "revolute", "axis": [0, 0, 1]},
                    "mass": 1.0,
                    "com": [0.1, 0, 0],
                    "inertia": {"ixx": 0.001, "iyy": 0.001, "izz": 0.001},
                }
            ],
        }
    )
    with pytest.raises(ClosureError) as info:
        build_model(parse_topology(yaml.safe_dump(data), "five_bar_plus.yaml"))
    assert "E_dep is singular" in str(info.value)
    assert "swing cannot be dependent" in str(info.value)
    assert "swing" in info.value.fix  # the suggested independent set contains it


def five_bar(folder: Path) -> GeneratedModel:
    """The five-bar generated into ``folder`` (a test's tmp_path: removed by pytest)."""
    generate(EXAMPLES / "five_bar.yaml", folder / "five_bar")
    return load_model(folder / "five_bar")


def test_simulation_passes_where_the_partition_degenerates(tmp_path: Path) -> None:
    """The partition-free runtime goes on where the exported partition degenerates.

    2 s of the five-bar falling through full turns: the exported partition's E_dep gets
    ~2000x worse conditioned (near-singular). Seen: relative energy drift 7e-11, Newton
    corrections <= 6e-12 rad per step.
    """
    m = five_bar(tmp_path)
    topology = load_topology(EXAMPLES / "five_bar.yaml")
    q, qd = ClosedChainNumeric(topology).project_consistent(np.zeros(5), np.zeros(5))
    traj = simulate(m, np.concatenate([q, qd]), 2.0, rtol=1e-10, atol=1e-10)
    assert traj.t[-1] == pytest.approx(2.0)
    n, p = 5, m.parameter_defaults
    energy = [float(sum(m.functions["energy"](x[:n], x[n:], p))) for x in traj.x]
    kinetic = [float(m.functions["energy"](x[:n], x[n:], p)[0]) for x in traj.x]
    assert energy_drift(energy, kinetic) < 1e-9
    residual = largest(np.abs(m.functions["closure"](x[:n], p)[0].full()).max() for x in traj.x)
    assert residual < 1e-11
    names = m.info["names"]["q"]
    dep = [names.index(d) for d in m.info["partition"]["dependent"]]
    rows = m.info["closure"]["independent_rows"]
    conds = [np.linalg.cond(m.functions["closure"](x[:n], p)[1].full()[rows][:, dep])
             for x in traj.x]  # fmt: skip
    assert largest(conds) > 1000 * conds[0]
    assert np.ptp(traj.x[:, :n], axis=0).max() > 3.0  # the links really turn


def test_topology_rejects_independent_without_loads() -> None:
    data = yaml.safe_load((EXAMPLES / "double_pendulum.yaml").read_text())
    data["independent"] = ["upper"]
    with pytest.raises(TopologyError, match="without loads"):
        parse_topology(yaml.safe_dump(data), "dp.yaml")
