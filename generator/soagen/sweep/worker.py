"""What a worker runs: the model it loads once, the base scenario, and batches of cases.

The model travels as a :class:`ModelBundle`: on this machine (serial runs and a
LocalCluster) the path of the model folder and of its compiled library; for a cluster
given by address the bytes of the few files a worker needs (model.json, the closure's
``.casadi``, the model's C, the compiled library), zlib-compressed and scattered once to
every worker. Each worker process keeps the loaded model in :data:`_LOADED` (one load per
process, whatever the number of batches). Every worker calls the same compiled library
(bit-for-bit the results of a serial run); a worker that cannot load it (another
platform) compiles the model's C itself, and its rows may then differ from a serial run's
in the last bits (docs/sweeps.md).
"""

from __future__ import annotations

import atexit
import hashlib
import json
import os
import shutil
import tempfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import casadi as ca

from soagen.runtime.model import GeneratedModel, compile_shared_library, load_compiled
from soagen.runtime.scenario_file import Scenario, load_scenario
from soagen.sweep.case_run import Outcome, run_case
from soagen.sweep.cases import Case
from soagen.sweep.study import Metric, Setting

INTERPRETED = ("closure",)
"""Functions a worker calls through CasADi's virtual machine rather than the compiled C:
the runtime differentiates the closure (ClosureProjection), which an external cannot."""


@dataclass(frozen=True)
class ModelBundle:
    """A generated model as it travels to the workers: a local path, or the files' bytes."""

    digest: str
    """sha256 of model.json and the compiled library: which model a worker has loaded."""
    folder: str | None = None
    library: str | None = None
    files: dict[str, bytes] | None = None
    """File name -> zlib-compressed bytes (``library.so`` is the compiled library)."""


def _model_files(folder: Path) -> list[str]:
    info = json.loads((folder / "model.json").read_text(encoding="utf-8"))
    interpreted = [info["functions"][f]["file"] for f in INTERPRETED if f in info["functions"]]
    return ["model.json", f"{info['name']}.c", *interpreted]


def bundle_model(folder: str | Path, library: str | Path, pack: bool) -> ModelBundle:
    """The bundle of a model folder and its compiled library (``pack``: as bytes)."""
    folder, library = Path(folder), Path(library)
    digest = hashlib.sha256((folder / "model.json").read_bytes() + library.read_bytes())
    if not pack:
        return ModelBundle(digest.hexdigest(), str(folder.resolve()), str(library.resolve()))
    files = {name: zlib.compress((folder / name).read_bytes(), 6) for name in _model_files(folder)}
    files["library.so"] = zlib.compress(library.read_bytes(), 6)
    return ModelBundle(digest.hexdigest(), files=files)


def load_case_model(folder: str | Path, library: str | Path) -> GeneratedModel:
    """A model whose functions are the compiled C (``closure`` interpreted, see INTERPRETED)."""
    folder = Path(folder)
    info = json.loads((folder / "model.json").read_text(encoding="utf-8"))
    functions = load_compiled(folder, Path(library).resolve())
    for name in set(INTERPRETED) & set(functions):
        functions[name] = ca.Function.load(str(folder / info["functions"][name]["file"]))
    return GeneratedModel(folder, info, functions)


_LOADED: dict[str, GeneratedModel] = {}
"""This process's loaded models by bundle digest (a worker loads its model once)."""

_SCENARIOS: dict[tuple[str, str], Scenario] = {}
"""This process's base scenarios by (bundle digest, scenario text digest)."""


def worker_model(bundle: ModelBundle) -> GeneratedModel:
    """The bundle's model, loaded once per process (unpacked into a temporary folder)."""
    if bundle.digest in _LOADED:
        return _LOADED[bundle.digest]
    if bundle.files is None:
        assert bundle.folder is not None and bundle.library is not None
        model = load_case_model(bundle.folder, bundle.library)
    else:
        folder = Path(tempfile.mkdtemp(prefix="soagen-sweep-worker-"))
        atexit.register(shutil.rmtree, folder, True)  # removed when the worker exits
        for name, data in bundle.files.items():
            (folder / name).write_bytes(zlib.decompress(data))
        try:
            model = load_case_model(folder, folder / "library.so")
        except RuntimeError:  # another platform: build the library from the model's C here
            model = load_case_model(folder, compile_shared_library(folder, folder / "local.so"))
    _LOADED[bundle.digest] = model
    return model


class _Named(os.PathLike[str]):
    """A path that reads ``real`` but shows as ``name`` (the user's path in every message)."""

    def __init__(self, real: Path, name: str) -> None:
        self.real, self.name = real, name

    def __fspath__(self) -> str:
        return str(self.real)

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True)
class Job:
    """What every case of a study shares: the base scenario's text, the settings, the metrics."""

    scenario_file: str
    """The scenario's path as the user gave it (shown in messages)."""
    scenario_text: str
    settings: tuple[Setting, ...]
    metrics: tuple[Metric, ...]
    variables: tuple[str, ...]


def base_scenario(model: GeneratedModel, digest: str, job: Job) -> Scenario:
    """The job's base scenario for ``model``, parsed once per process."""
    key = (digest, hashlib.sha256(job.scenario_text.encode("utf-8")).hexdigest())
    if key not in _SCENARIOS:
        with tempfile.TemporaryDirectory(prefix="soagen-sweep-scenario-") as tmp:
            real = Path(tmp) / "scenario.yaml"
            real.write_text(job.scenario_text, encoding="utf-8")
            named = cast(Any, _Named(real, job.scenario_file))
            _SCENARIOS[key] = load_scenario(named, model)
    return _SCENARIOS[key]


@dataclass(frozen=True)
class Task:
    """A case as sent to a worker: the case, whether to keep its trajectory, a refusal."""

    case: Case
    keep_trajectory: bool = False
    refusal: str | None = None


def run_batch(bundle: ModelBundle, job: Job, tasks: list[Task]) -> list[Outcome]:
    """Run a batch of cases on this process's copy of the model (the unit of work of a worker)."""
    model = worker_model(bundle)
    base = base_scenario(model, bundle.digest, job)
    return [
        run_case(
            model,
            base,
            job.settings,
            job.metrics,
            t.case,
            list(job.variables),
            t.keep_trajectory,
            t.refusal,
        )
        for t in tasks
    ]
