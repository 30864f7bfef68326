"""generated/ holds the output of every example and must equal a fresh generation.

Run ``pytest tests/codegen/test_generated_is_fresh.py --update-generated`` after a change that
alters generated code; the backend of each folder is read from its own model.json.
"""

from __future__ import annotations

import difflib
import json
from pathlib import Path

import pytest

from soagen.folders import replace_dir_atomically
from soagen.pipeline import generate
from tests.conftest import EXAMPLES, GENERATED

TOPOLOGIES = sorted(EXAMPLES.glob("*.yaml"))


def backend_of(name: str) -> str:
    info = GENERATED / name / "model.json"
    return json.loads(info.read_text())["backend"] if info.exists() else "casadi"


def tree_diff(old: Path, new: Path) -> str:
    """Unified diff of two folders (sorted paths; binary files by size)."""
    names = sorted(
        {
            p.relative_to(d).as_posix()
            for d in (old, new)
            if d.exists()
            for p in d.rglob("*")
            if p.is_file()
        }
    )
    out: list[str] = []
    for name in names:
        a = (old / name).read_text().splitlines() if (old / name).exists() else []
        b = (new / name).read_text().splitlines() if (new / name).exists() else []
        out += difflib.unified_diff(a, b, f"committed/{name}", f"fresh/{name}", lineterm="", n=1)
    return "\n".join(out[:200])


def test_every_example_has_a_generated_folder() -> None:
    names = {t.stem for t in TOPOLOGIES}
    assert names == {p.name for p in GENERATED.iterdir() if p.is_dir()}


@pytest.mark.parametrize("topology", TOPOLOGIES, ids=[t.stem for t in TOPOLOGIES])
def test_generated_is_fresh(topology: Path, tmp_path: Path, update_generated: bool) -> None:
    fresh = tmp_path / topology.stem
    generate(topology, fresh, backend=backend_of(topology.stem))
    committed = GENERATED / topology.stem
    if update_generated:
        replace_dir_atomically(committed, lambda tmp: _copy(fresh, tmp))
        return
    diff = tree_diff(committed, fresh)
    assert not diff, f"{committed} is stale; run pytest --update-generated\n{diff}"


def _copy(src: Path, dst: Path) -> None:
    for p in sorted(src.iterdir()):
        (dst / p.name).write_bytes(p.read_bytes())
