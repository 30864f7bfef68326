"""Emission: deterministic, atomic, loadable without soagen, and C that compiles and agrees."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from soagen.codegen import emit
from soagen.pipeline import generate
from soagen.runtime.model import compile_shared_library, load_compiled, load_model
from tests.conftest import EXAMPLES

ARM = EXAMPLES / "seven_link_arm.yaml"


@pytest.fixture(scope="module")
def arm_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("gen") / "seven_link_arm"
    generate(ARM, out)
    return out


def tree_bytes(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def test_same_topology_gives_byte_identical_files(arm_dir: Path, tmp_path: Path) -> None:
    generate(ARM, tmp_path / "again")
    assert tree_bytes(arm_dir) == tree_bytes(tmp_path / "again")


def test_files_name_no_absolute_path(arm_dir: Path) -> None:
    for name, data in tree_bytes(arm_dir).items():
        assert str(ARM.parent).encode() not in data, name
        assert str(arm_dir).encode() not in data, name


def test_failed_generation_leaves_the_old_folder(
    arm_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "model"
    generate(ARM, out)
    before = tree_bytes(out)

    def half_write(folder: Path, *args: object, **kwargs: object) -> None:
        (folder / "model.json").write_text("{partial")
        raise RuntimeError("disk full")

    monkeypatch.setattr("soagen.pipeline.write_model_files", half_write)
    with pytest.raises(RuntimeError, match="disk full"):
        generate(ARM, out)
    assert tree_bytes(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model"]


def test_model_json_describes_every_function(arm_dir: Path) -> None:
    info = json.loads((arm_dir / "model.json").read_text())
    assert info["dof"] == {"total": 7, "joints": 7, "independent": 7, "dependent": 0, "pseudo": 0}
    assert info["sizes"] == {"q": 7, "qd": 7, "tau": 7, "p": 3, "x": 14}
    model = load_model(arm_dir)
    for name, spec in info["functions"].items():
        f = model.functions[name]
        assert f.name() == spec["c_name"]
        assert {n: list(f.size_in(n)) for n in f.name_in()} == spec["inputs"]
        assert {n: list(f.size_out(n)) for n in f.name_out()} == spec["outputs"]


def test_functions_load_without_soagen(arm_dir: Path) -> None:
    """A fresh interpreter that never imports soagen evaluates the saved ode."""
    code = (
        "import sys, casadi as ca\n"
        "f = ca.Function.load(sys.argv[1])\n"
        "print(float(f(x=[0.1] * 14, u=[0] * 7, p=[2.0, 0.8, 0.3])['xdot'][7]))\n"
        "assert 'soagen' not in sys.modules\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", code, str(arm_dir / "seven_link_arm_ode.casadi")],
        capture_output=True,
        text=True,
        check=True,
    )
    assert np.isfinite(float(run.stdout))


def test_emitted_c_compiles_without_warnings_and_agrees(arm_dir: Path, tmp_path: Path) -> None:
    lib = compile_shared_library(arm_dir, tmp_path / "libarm.so")  # -Wall -Wextra -Werror
    compiled = load_compiled(arm_dir, lib)
    model = load_model(arm_dir)
    rng = np.random.default_rng(0)
    values = {
        "q": rng.normal(size=7),
        "qd": rng.normal(size=7),
        "qdd": rng.normal(size=7),
        "tau": rng.normal(size=7),
        "p": model.parameter_defaults,
        "x": rng.normal(size=14),
        "u": rng.normal(size=7),
    }
    for name, f in model.functions.items():
        args = [values[n] for n in f.name_in()]
        for k, (a, b) in enumerate(
            zip(
                f(*args) if f.n_out() > 1 else [f(*args)],
                compiled[name](*args) if f.n_out() > 1 else [compiled[name](*args)],
                strict=True,
            )
        ):
            np.testing.assert_allclose(
                b.full(), a.full(), rtol=1e-14, atol=1e-13, err_msg=f"{name} output {k}"
            )


WARNINGS = ("-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror")
"""README: the generated C compiles with these and -Wno-unused-parameter."""


def test_warning_flags_the_readme_states(arm_dir: Path) -> None:
    """With -Wno-unused-parameter: no warning; without, CasADi's unused iw, w, mem warn."""
    source = str(arm_dir / "seven_link_arm.c")
    run = [["gcc", *WARNINGS, *extra, "-c", source, "-o", os.devnull] for extra in
           (["-Wno-unused-parameter", "-pedantic-errors"], [])]  # fmt: skip
    passing, failing = (subprocess.run(r, capture_output=True, text=True) for r in run)
    assert passing.returncode == 0 and passing.stderr == ""
    assert failing.returncode != 0 and "unused parameter" in failing.stderr


def test_header_gives_work_sizes_never_zero(arm_dir: Path, tmp_path: Path) -> None:
    """Every function's <f>_SZ_IW_ALLOC and _SZ_W_ALLOC: max(1, SZ_*), usable as array sizes."""
    header = (arm_dir / "seven_link_arm.h").read_text()
    sizes = re.findall(r"^#define (\w+)_SZ_(IW|W) (\d+)$", header, flags=re.MULTILINE)
    info = json.loads((arm_dir / "model.json").read_text())
    assert {f for f, _, _ in sizes} == {spec["c_name"] for spec in info["functions"].values()}
    assert any(n == "0" for _, _, n in sizes)  # the case the _ALLOC sizes are for
    for f, kind, n in sizes:
        assert f"#define {f}_SZ_{kind}_ALLOC {max(1, int(n))}\n" in header
    user = tmp_path / "user.c"
    user.write_text('#include "seven_link_arm.h"\n' + "".join(
        f"casadi_real w_{f}[{f}_SZ_W_ALLOC];\ncasadi_int iw_{f}[{f}_SZ_IW_ALLOC];\n"
        for f in {f for f, _, _ in sizes}))  # fmt: skip
    run = subprocess.run(["gcc", *WARNINGS, "-pedantic-errors", f"-I{arm_dir}", "-c",
                          str(user), "-o", os.devnull], capture_output=True, text=True)  # fmt: skip
    assert run.returncode == 0, run.stderr


def test_template_field_missing_is_an_error() -> None:
    import jinja2

    with pytest.raises(jinja2.UndefinedError):
        emit.render_template("model_README.md.j2", model={}, functions=[], backend="casadi")


def test_sympy_backend_writes_equations(tmp_path: Path) -> None:
    generate(EXAMPLES / "double_pendulum.yaml", tmp_path / "dp", backend="sympy")
    tex = (tmp_path / "dp" / "double_pendulum_eom.tex").read_text()
    txt = (tmp_path / "dp" / "double_pendulum_eom.txt").read_text()
    assert r"\cos{\left(\theta_{\mathrm{lower}} \right)}" in tex
    assert "M[1,1] = 9*m2/400" in txt


def test_replacing_the_current_folder_keeps_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """--out . (empty, then a previous model with force): the folder itself is kept."""
    folder = tmp_path / "here"
    folder.mkdir()
    monkeypatch.chdir(folder)
    inode = folder.stat().st_ino
    generate(EXAMPLES / "double_pendulum.yaml", Path("."))
    generate(ARM, Path("."), force=True)
    assert folder.stat().st_ino == inode and Path.cwd().resolve() == folder.resolve()
    assert json.loads((folder / "model.json").read_text())["name"] == "seven_link_arm"
    assert not list(folder.glob("double_pendulum*"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["here"]
