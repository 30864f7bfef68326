"""Fixtures of the sweep tests: committed model folders as the "generated" model, a cache.

``generate_copy`` stands in for soagen.pipeline.generate: it copies the committed
generated/<model> (tests/codegen/test_generated_is_fresh.py keeps those equal to a fresh
generation), so these tests spend their seconds on the runs, not on code generation.
The compiled libraries go to a per-session cache (SOAGEN_CACHE), compiled once.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from tests.conftest import GENERATED


@pytest.fixture(scope="session")
def sweep_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("soagen-cache")


@pytest.fixture(autouse=True)
def _cache(sweep_cache: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    monkeypatch.setenv("SOAGEN_CACHE", str(sweep_cache))
    yield


def generate_copy(topology: str, folder: Path) -> None:
    """The committed model folder of ``topology`` (examples/<name>.yaml) copied to ``folder``."""
    shutil.copytree(GENERATED / Path(topology).stem, folder)


@pytest.fixture
def generate() -> Callable[[str, Path], None]:
    return generate_copy
