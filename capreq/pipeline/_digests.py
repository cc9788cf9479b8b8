"""Content digests of artifacts and library code, the cache-key parts of each stage, and its provenance.

A stage's provenance, ``provenance/<stage>.json``, is what its artifacts were made from: the digests
of the artifacts it read and of those it wrote, and which command wrote them. Every writer of a
stage's artifacts records it (the pipeline's tasks through `stage_outputs`, the commands that label
and learn without Prefect through `record_provenance`); `capreq.pipeline.stale_stages` reads it.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from capreq.artifacts import PROVENANCE_DIR, TRIALS_SOURCE_FILE
from capreq.config import ExperimentConfig
from capreq.io import file_digest, object_digest, write_json
from capreq.pipeline._stages import artifact_path, stage_spec


def artifact_digest(path: str | Path) -> str | None:
    """Content digest of a file, or of every file under a folder; None when it does not exist."""
    path = Path(path)
    if path.is_file():
        return file_digest(path)
    if path.is_dir():
        parts = [
            (str(p.relative_to(path)), file_digest(p))
            for p in sorted(path.rglob("*"))
            if p.is_file() and not p.name.startswith(".")
        ]
        return object_digest(parts) if parts else None
    return None


def current_digests(exp_dir: str | Path, names: Iterable[str]) -> dict[str, str | None]:
    """Digest of each named artifact as it is on disk now (None: missing)."""
    return {name: artifact_digest(artifact_path(exp_dir, name)) for name in names}


def stale_outputs(exp_dir: str | Path, recorded: Mapping[str, str | None]) -> list[str]:
    """Artifacts whose digest on disk differs from the one a (cached) stage result recorded."""
    return [
        name for name, digest in recorded.items() if artifact_digest(artifact_path(exp_dir, name)) != digest
    ]


def stage_outputs(exp_dir: str | Path, stage: str) -> dict[str, Any]:
    """What a stage task returns: its artifact paths and their content digests.

    It also records the stage's provenance (`record_provenance`, by "capreq run"): every task calls
    it last, once its artifacts are written. The provenance is kept apart from what is returned, so
    the cache keys of the stages that follow are what they were.
    """
    spec = stage_spec(stage)
    paths = {name: str(artifact_path(exp_dir, name)) for name in spec.writes}
    digests = current_digests(exp_dir, spec.writes)
    # kept imported trials were made from their file, not from the sampled teams
    inputs: dict[str, str | None] | None = {} if stage == "simulate" and _imported(exp_dir) else None
    record_provenance(exp_dir, stage, by="capreq run", inputs=inputs, outputs=digests)
    return {"stage": stage, "paths": paths, "digests": digests}


def _imported(exp_dir: str | Path) -> bool:
    """Whether the folder's trials_source.json says its trials were imported."""
    try:
        record = json.loads((Path(exp_dir) / TRIALS_SOURCE_FILE).read_text())
    except (OSError, ValueError):
        return False
    return isinstance(record, dict) and record.get("source") == "imported"


def provenance_path(exp_dir: str | Path, stage: str) -> Path:
    """Where a stage's provenance record lives: ``<exp_dir>/provenance/<stage>.json``."""
    return Path(exp_dir) / PROVENANCE_DIR / f"{stage_spec(stage).name}.json"


def record_provenance(
    exp_dir: str | Path,
    stage: str,
    *,
    by: str,
    inputs: Mapping[str, str | None] | None = None,
    outputs: Mapping[str, str | None] | None = None,
) -> dict[str, Any]:
    """Record what a stage's artifacts, just written, were made from (atomically).

    Parameters
    ----------
    exp_dir : str or Path
        The experiment's folder.
    stage : str
        The stage whose artifacts were written.
    by : str
        The command that wrote them ("capreq run", "capreq import-trials", ...).
    inputs : mapping, optional
        The digests of what they were made from (default: the stage's inputs as they are on disk,
        which a writer holding the experiment's lock read); ``{}`` for trials imported from a file.
    outputs : mapping, optional
        The digests of the artifacts written (default: as they are on disk).

    Returns
    -------
    dict
        The record: stage, by, inputs, outputs.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     _ = (Path(tmp) / "trials.parquet").write_bytes(b"trials")
    ...     record = record_provenance(tmp, "label", by="capreq casestudy")
    ...     stored = provenance_path(tmp, "label").is_file()
    ...     read = record["inputs"] == {"trials": file_digest(Path(tmp) / "trials.parquet")}
    >>> read, record["outputs"], stored  # labels.parquet was not written here
    (True, {'labels': None}, True)
    """
    spec = stage_spec(stage)
    record = {
        "stage": spec.name,
        "by": by,
        "inputs": dict(current_digests(exp_dir, spec.reads) if inputs is None else inputs),
        "outputs": dict(current_digests(exp_dir, spec.writes) if outputs is None else outputs),
    }
    write_json(record, provenance_path(exp_dir, stage))
    return record


def stage_config(config: ExperimentConfig, stage: str) -> dict[str, Any]:
    """The JSON-ready config sections a stage's result depends on (the config part of its cache key)."""
    dump = config.section_dump(*stage_spec(stage).sections)
    if stage == "sample":  # which teams to try: not the task kinds or thresholds
        dump["tasks"] = [
            {k: v for k, v in t.items() if k not in ("kind", "threshold_s")} for t in dump["tasks"]
        ]
    if stage == "simulate":
        # Trials depend on each task's kind, not on its sampling rules (the teams digest covers
        # those); on its threshold and the labeling rule only when teams stop once decided
        # (labeling.sequential).
        sequential = config.labeling.sequential != "none"
        keep = ("name", "kind", "threshold_s") if sequential else ("name", "kind")
        dump["tasks"] = [{k: t[k] for k in keep} for t in dump["tasks"]]
        if not sequential:
            dump.pop("labeling")
    if "sim" in dump:  # simulate and execute: the worker count changes no outcome
        dump["sim"] = {k: v for k, v in dump["sim"].items() if k != "workers"}
    if stage == "label":  # a sequential rule's N is sim.trials
        dump["sim_trials"] = config.sim.trials
    return dump


def code_digest(modules: Sequence[str]) -> str:
    """Digest of the source of library modules (a package: all its .py files); absent ones count too.

    The modules are found without being imported. The digest covers each name and the file names
    and bytes of its sources, so an edit, a new module in a package, or a module that appears or
    vanishes all change it.

    Parameters
    ----------
    modules : sequence of str
        Dotted module or package names ("capreq.sim", "capreq.trials._labels"), in a fixed order.

    Returns
    -------
    str
        A SHA-256 hex digest (64 characters).

    Examples
    --------
    >>> digest = code_digest(["capreq.space"])
    >>> len(digest), digest == code_digest(["capreq.space"])
    (64, True)
    >>> code_digest(["no_such_module"]) == code_digest([])  # the name of an absent module counts
    False
    """
    digest = hashlib.sha256()
    for name in modules:
        digest.update(name.encode())
        for source in _module_sources(name):
            digest.update(source.name.encode())
            digest.update(source.read_bytes())
    return digest.hexdigest()


def _find_spec(name: str) -> importlib.machinery.ModuleSpec | None:
    """A module's spec found package by package on the file system, importing none of them.

    `importlib.util.find_spec("a.b.c")` imports `a.b` first: for `capreq.experiment._plans` that is
    the whole experiment package (the simulator, the solvers), which a cached stage never needs.
    """
    top, *rest = name.split(".")
    spec = importlib.util.find_spec(top)
    for part in rest:
        if spec is None or not spec.submodule_search_locations:
            return None
        spec = importlib.machinery.PathFinder.find_spec(
            f"{spec.name}.{part}", list(spec.submodule_search_locations)
        )
    return spec


def _module_sources(name: str) -> list[Path]:
    """The .py files of a module or package, found without importing it; [] when it does not exist."""
    try:
        spec = _find_spec(name)
    except (ImportError, ValueError):
        return []
    if spec is None or spec.origin is None:
        return []
    origin = Path(spec.origin)
    if spec.submodule_search_locations:  # a package: every module below it, subpackages included
        return sorted(origin.parent.rglob("*.py"))
    return [origin]


def stage_key_parts(config: ExperimentConfig, stage: str) -> dict[str, Any]:
    """Config sections and library-code digest that, with input digests, key a stage's cache.

    Only what the stage reads is in it: changing `learning` leaves the sample, simulate and label
    keys alone, and the simulate key holds each task's name and kind only (not its threshold) and
    no `sim.workers`.

    Parameters
    ----------
    config : ExperimentConfig
        The experiment's config.
    stage : str
        A stage name (see STAGES).

    Returns
    -------
    dict
        "stage" (the name), "config" (the JSON-ready sections of `stage_config`) and "code" (the
        `code_digest` of the stage's library code).

    Raises
    ------
    ConfigError
        When the stage name is unknown.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> parts = stage_key_parts(config, "learn")
    >>> sorted(parts), list(parts["config"])
    (['code', 'config', 'stage'], ['agent_types', 'tasks', 'labeling', 'learning'])
    >>> tasks = stage_key_parts(config, "simulate")["config"]["tasks"]
    >>> [sorted(task) for task in tasks]  # teams stop once decided, so the thresholds count
    [['kind', 'name', 'threshold_s'], ['kind', 'name', 'threshold_s']]
    >>> fixed = example_config(labeling={"sequential": "none"})
    >>> stage_key_parts(fixed, "simulate")["config"]["tasks"]  # every trial runs: kinds only
    [{'name': 'look', 'kind': 'explore'}, {'name': 'fetch', 'kind': 'pick_light'}]
    """
    return {
        "stage": stage,
        "config": stage_config(config, stage),
        "code": code_digest(stage_spec(stage).code),
    }
