"""The soagen command: generate, info, schema, and exit status 2 on bad input."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import jsonschema
import pytest
import yaml

from soagen.cli import main
from tests.conftest import EXAMPLES


def test_generate_writes_the_folder_and_reports(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert (
        main(["generate", str(EXAMPLES / "double_pendulum.yaml"), "--out", str(tmp_path / "dp")])
        == 0
    )
    captured = capsys.readouterr()
    assert (
        "wrote" in captured.out
        and "double_pendulum: 2 joint DOF, 2 independent, 0 pseudo" in captured.out
    )
    assert "mass matrix" in captured.err  # progress per stage
    assert (tmp_path / "dp" / "model.json").exists()


def test_generate_default_folder_is_generated_name(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.chdir(tmp_path)
    assert main(["generate", str(EXAMPLES / "double_pendulum.yaml"), "--quiet"]) == 0
    assert (tmp_path / "generated" / "double_pendulum" / "double_pendulum.c").exists()


def test_sympy_backend_refuses_large_models(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    code = main(
        [
            "generate",
            str(EXAMPLES / "seven_link_arm.yaml"),
            "--backend",
            "sympy",
            "--out",
            str(tmp_path / "x"),
        ]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "use --backend casadi" in err
    assert not (tmp_path / "x").exists()


def test_info_table(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["info", str(EXAMPLES / "seven_link_arm.yaml")]) == 0
    out = capsys.readouterr().out
    assert "1 arm(s), 0 load(s), 7 joint DOF (all independent: a tree)" in out
    assert out.count("revolute") == 7


def test_schema_is_json_that_accepts_every_example(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    for example in EXAMPLES.glob("*.yaml"):
        jsonschema.validate(yaml.safe_load(example.read_text()), schema)


def test_console_script_exit_status(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "name: x\narms:\n  - name: a\n    links:\n      - {name: l, mass: -1,"
        " joint: {type: revolute, axis: [0, 0, 1]}}\n"
    )
    run = subprocess.run(
        ["soagen", "generate", str(bad), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2
    assert run.stderr.startswith(f"soagen: {bad}:5: negative mass")
    assert "Traceback" not in run.stderr
    assert not (tmp_path / "o").exists()


def test_validate_passes_on_a_closed_chain_and_fails_past_tolerance(capsys) -> None:  # type: ignore[no-untyped-def]
    args = ["validate", str(EXAMPLES / "five_bar.yaml"), "--states", "3", "--duration", "0.1"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "qdd" in out and "grasp wrenches" in out and "base wrenches" in out and "PASS" in out
    assert main([*args, "--tol", "1e-30"]) == 1  # no real comparison is exact to 1e-30
    assert "FAIL" in capsys.readouterr().out


def test_validate_tree(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["validate", str(EXAMPLES / "double_pendulum.yaml"), "--states", "3"]) == 0
    assert "PASS" in capsys.readouterr().out


def test_info_proposes_pseudo_joints_for_deficient_arms(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["info", str(EXAMPLES / "two_arms_bar.yaml")]) == 0
    out = capsys.readouterr().out
    assert "closure: 10 rows (4 pseudo-joint locks), rank 10" in out
    assert "6 dependent, 2 independent" in out
    assert "kinematically deficient" not in out  # each 4-DOF arm has its 2 pseudo joints


def test_info_proposes_only_the_pseudo_joints_an_arm_lacks(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """Without its pseudo joints each 4-DOF arm lacks 2; the planar five-bar lacks 1.

    The five-bar's out-of-plane directions are redundant rows (no arm moves in them):
    no pseudo joint is proposed there, only the in-plane direction its 2R arm lacks.
    """
    text = (EXAMPLES / "two_arms_bar.yaml").read_text()
    data = yaml.safe_load(text)
    for arm in data["arms"]:  # each pseudo joint fixed at its zero: the same geometry
        for link in arm["links"]:
            if link["joint"]["type"] == "pseudo":
                link["joint"] = {"type": "fixed"}
    bare = tmp_path / "bare.yaml"
    bare.write_text(yaml.safe_dump(data, sort_keys=False))
    assert main(["info", str(bare)]) == 0
    out = capsys.readouterr().out
    assert out.count("joint: {type: pseudo, motion:") == 4  # 2 per arm
    assert out.count("needs 2 more pseudo joint(s) there (it has 0)") == 2
    assert main(["info", str(EXAMPLES / "five_bar.yaml")]) == 0
    out = capsys.readouterr().out
    assert out.count("joint: {type: pseudo, motion:") == 1
    assert "arm 'left' is kinematically deficient" in out


@pytest.mark.parametrize("example", sorted(EXAMPLES.glob("*.yaml")), ids=lambda p: p.stem)
def test_validate_passes_on_every_example(example, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["validate", str(example), "--states", "4", "--duration", "0.1"]) == 0
    assert "PASS" in capsys.readouterr().out


DATA = Path(__file__).parent / "data"


def test_a_joint_moving_no_inertia_is_a_user_error(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """A point mass on a revolute axis: the numeric mass-matrix check names the joint."""
    code = main(["generate", str(DATA / "rev_axis.yaml"), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "the mass matrix is singular: coordinate 'a2' moves no inertia" in err
    assert f"{DATA / 'rev_axis.yaml'}:6:" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("name", ["oneload", "pseudo_tip_load"])
def test_payloads_and_pseudo_joints_under_loads_generate(name: str, tmp_path: Path) -> None:
    assert main(["generate", str(DATA / f"{name}.yaml"), "--out", str(tmp_path / "o"),
                 "--quiet"]) == 0  # fmt: skip
    assert main(["validate", str(DATA / f"{name}.yaml"), "--states", "3",
                 "--duration", "0.1"]) == 0  # fmt: skip


def test_info_and_generate_count_the_same_joint_dof(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """The cart: 8 joint DOF plus 4 pseudo joints, in both commands' summaries."""
    cart = str(EXAMPLES / "two_wheeled_cart.yaml")
    assert main(["info", cart]) == 0
    assert "8 joint DOF (+4 pseudo)" in capsys.readouterr().out.splitlines()[0]
    assert main(["generate", cart, "--out", str(tmp_path / "cart"), "--quiet"]) == 0
    assert "8 joint DOF, 3 independent, 4 pseudo" in capsys.readouterr().out


def test_version(capsys) -> None:  # type: ignore[no-untyped-def]
    from soagen import __version__

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out == f"soagen {__version__}\n"


def test_force_replaces_a_previous_model_through_a_link(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """--force replaces the model a link points at; the link stays, nothing is left beside."""
    model = tmp_path / "model"
    assert main(["generate", str(EXAMPLES / "double_pendulum.yaml"), "--out", str(model),
                 "--quiet"]) == 0  # fmt: skip
    (tmp_path / "link").symlink_to(model)
    argv = ["generate", str(EXAMPLES / "seven_link_arm.yaml"), "--out", str(tmp_path / "link")]
    assert main([*argv, "--quiet"]) == 2
    assert "give --force" in capsys.readouterr().err
    assert json.loads((model / "model.json").read_text())["name"] == "double_pendulum"
    assert main([*argv, "--quiet", "--force"]) == 0
    assert (tmp_path / "link").is_symlink()
    assert json.loads((model / "model.json").read_text())["name"] == "seven_link_arm"
    assert not list(model.glob("double_pendulum*"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "model"]


def test_simulate_replaces_a_previous_run_only_with_force(tmp_path: Path) -> None:
    """A run folder carries run.json; --force replaces such a folder and nothing else."""
    scenario = tmp_path / "s.yaml"
    scenario.write_text("duration: 0.05\ninitial: {q: {upper: 0.3}}\n")
    topology, out = str(EXAMPLES / "double_pendulum.yaml"), tmp_path / "run"
    argv = ["simulate", topology, "--scenario", str(scenario), "--out", str(out)]
    assert main(argv) == 0
    info = json.loads((out / "run.json").read_text())
    assert info["model"] == "double_pendulum" and info["incomplete"] is None
    assert set(info["files"]) <= {"trajectory.csv", "trajectory.png"}
    first = (out / "trajectory.csv").read_bytes()
    assert main(argv) == 2  # a previous run: refused without --force, left as it was
    assert (out / "trajectory.csv").read_bytes() == first
    assert main([*argv, "--force"]) == 0
    assert (out / "trajectory.csv").read_bytes() == first  # the same run, the same bytes


def test_import_prints_a_urdf_chain_as_a_yaml_arm(capsys) -> None:  # type: ignore[no-untyped-def]
    """Soagen import: the Panda's chain as an arm that a topology file reads back."""
    urdf = Path(__file__).parent / "data" / "urdf" / "panda.urdf"
    assert main(["import", str(urdf), "--root", "panda_link0", "--tip", "panda_hand"]) == 0
    arm = yaml.safe_load(capsys.readouterr().out)
    arm = arm[0] if isinstance(arm, list) else arm
    joints = [link["joint"]["type"] for link in arm["links"]]
    assert joints.count("revolute") == 7  # the fingers are off the chain, merged
    assert main(["import", str(urdf), "--tip", "no_such_link"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no_such_link" in err
