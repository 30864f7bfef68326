"""Stage 7: use a generated model folder: load its functions, compile and load its C.

Nothing here imports the symbolic stages: a model folder written by ``soagen generate``
is used through casadi and the C compiler alone.
"""

from __future__ import annotations

import json
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca

C_FLAGS: tuple[str, ...] = (
    "-std=c99",
    "-O2",
    "-Wall",
    "-Wextra",
    "-pedantic",
    "-Werror",
    "-Wno-unused-parameter",
)
"""Warnings as errors; CasADi's own harness also silences unused parameters."""


@dataclass(frozen=True)
class GeneratedModel:
    """A model folder: its description (model.json) and its functions by short name."""

    folder: Path
    info: dict[str, Any]
    functions: dict[str, ca.Function]

    @property
    def parameter_defaults(self) -> list[float]:
        """Default p, in the order of the ``p`` input."""
        return [self.info["parameters"][n]["default"] for n in self.info["names"]["p"]]


def load_model(folder: str | Path) -> GeneratedModel:
    """Load model.json and every ``<model>_<function>.casadi`` of a model folder."""
    folder = Path(folder)
    info = json.loads((folder / "model.json").read_text(encoding="utf-8"))
    functions = {
        name: ca.Function.load(str(folder / spec["file"]))
        for name, spec in info["functions"].items()
    }
    return GeneratedModel(folder, info, functions)


def compile_shared_library(
    folder: str | Path, out: str | Path | None = None, flags: tuple[str, ...] = C_FLAGS
) -> Path:
    """Compile ``<model>.c`` of a model folder into a shared library; return its path."""
    folder = Path(folder)
    info = json.loads((folder / "model.json").read_text(encoding="utf-8"))
    source = folder / f"{info['name']}.c"
    lib = Path(out) if out else folder / f"lib{info['name']}.so"
    subprocess.run(
        ["gcc", *flags, "-fPIC", "-shared", str(source), "-o", str(lib), "-lm"],
        check=True,
        capture_output=True,
        text=True,
    )
    return lib


def load_compiled(folder: str | Path, lib: str | Path) -> dict[str, ca.Function]:
    """The compiled C functions of a model folder, callable like the CasADi ones."""
    info = json.loads((Path(folder) / "model.json").read_text(encoding="utf-8"))
    return {name: ca.external(spec["c_name"], str(lib)) for name, spec in info["functions"].items()}
