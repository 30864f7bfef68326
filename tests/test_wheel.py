"""Packaging: a wheel carries the templates, and a wheel install generates a model.

The wheel is built from a copy of the sources (pyproject.toml, README.md, generator/,
templates/), installed into a fresh virtual environment that sees the system's packages
(no download), and run from a temporary folder: ``soagen.__file__`` must be the wheel's,
not the editable install's.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

from tests.conftest import EXAMPLES

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_install_generates_the_cart(tmp_path: Path) -> None:
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc")
    for name in ("generator", "templates"):
        shutil.copytree(ROOT / name, src / name, ignore=ignore)
    dist = tmp_path / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "--quiet", "-w", str(dist), str(src)], check=True, capture_output=True,
                   timeout=120)  # fmt: skip
    (wheel,) = dist.glob("soagen-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    for template in (ROOT / "templates").rglob("*.j2"):
        assert f"soagen/templates/{template.relative_to(ROOT / 'templates')}" in names

    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)],
                   check=True, capture_output=True, timeout=120)  # fmt: skip
    python = venv / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--no-deps", "--no-index",
                    str(wheel)], check=True, capture_output=True, timeout=120)  # fmt: skip
    work = tmp_path / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # only the venv's paths
    where = subprocess.run([str(python), "-c", "import soagen; print(soagen.__file__)"],
                           cwd=work, env=env, check=True, capture_output=True,
                           text=True)  # fmt: skip
    assert Path(where.stdout.strip()).is_relative_to(venv), where.stdout
    out = work / "cart"
    run = subprocess.run([str(venv / "bin" / "soagen"), "generate",
                          str(EXAMPLES / "two_wheeled_cart.yaml"), "--out", str(out),
                          "--target", "c-runtime", "--quiet"],
                         cwd=work, env=env, capture_output=True, text=True,
                         timeout=120)  # fmt: skip
    assert run.returncode == 0, run.stderr
    info = json.loads((out / "model.json").read_text())
    assert info["name"] == "two_wheeled_cart"
    assert "two_wheeled_cart" in (out / "README.md").read_text()  # model_README.md.j2
    assert "static void rk4(" in (out / "simulate.c").read_text()  # c_runtime/simulate.c.j2
