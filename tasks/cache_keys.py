"""A stage's Prefect cache key and its cached result, found without importing Prefect or the stage.

The key is the one Prefect computes from `tasks.common.stage_policy` for the stage's task: the hash
of three parts, in the order Prefect's compound policy keeps them (StageConfigKey, TaskSource,
Inputs without `config`), each hashed as Prefect's `hash_objects` hashes JSON-native values (MD5 of
the sorted JSON of `(args, kwargs)`). The task's source is read from its module file as
`inspect.getsource` reads it. The record sits in the experiment's `.cache/<key>` (Prefect's result
store). tests/flows/test_cache_keys.py checks every stage's key against Prefect's own.

Anything this cannot hash as Prefect would (a value JSON does not carry losslessly) gives None: the
caller then lets Prefect decide, so a wrong answer here can only cost time, never a stale result.
"""

from __future__ import annotations

import ast
import base64
import hashlib
import inspect
import json
import pickle
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from capreq.artifacts import CACHE_DIR
from capreq.config import ExperimentConfig
from capreq.io import file_digest
from capreq.pipeline import (
    StagePlan,
    current_digests,
    missing_outputs,
    stage_key_parts,
    stage_spec,
    stale_outputs,
)

TASKS_DIR = Path(__file__).resolve().parent


def task_file(stage: str) -> Path:
    """The module of a stage's task (tasks/<stage>.py; its function has the stage's name)."""
    return TASKS_DIR / f"{stage}.py"


def task_source(stage: str) -> str:
    """The stage task's source as `inspect.getsource` gives it: from its first decorator to its end."""
    path = task_file(stage)
    text = path.read_text()
    for node in ast.parse(text).body:
        if isinstance(node, ast.FunctionDef) and node.name == stage:
            first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
            lines = text.splitlines(keepends=True)
            return "".join(inspect.getblock(lines[first - 1 :]))
    raise LookupError(f"{path} defines no function {stage!r}")


def _lossless(obj: Any) -> bool:
    """Whether JSON carries `obj` as it is (Prefect tags tuples and non-string keys otherwise)."""
    if isinstance(obj, tuple):
        return False
    if isinstance(obj, list):
        return all(_lossless(item) for item in obj)
    if isinstance(obj, dict):
        if not all(isinstance(key, str) for key in obj) or set(obj) & {"__tuple__", "__dict__"}:
            return False
        return all(_lossless(value) for value in obj.values())
    return obj is None or isinstance(obj, str | int | float | bool)


def prefect_hash(*args: Any) -> str | None:
    """Prefect's `hash_objects(*args)` for JSON-native arguments; None for anything else."""
    if not all(_lossless(arg) for arg in args):
        return None
    try:
        payload = json.dumps((args, {}), sort_keys=True)
    except (TypeError, ValueError):
        return None
    return hashlib.md5(payload.encode(), usedforsecurity=False).hexdigest()


def stage_cache_key(
    config: ExperimentConfig, exp_dir: str | Path, stage: str, inputs: dict[str, str | None]
) -> str | None:
    """The cache key Prefect gives the stage's task called with (config, str(exp_dir), inputs)."""
    config_part = prefect_hash(
        {**stage_key_parts(config, stage), "task_module": file_digest(task_file(stage))}
    )
    source_part = prefect_hash(task_source(stage))
    inputs_part = prefect_hash({"exp_dir": str(exp_dir), "inputs": inputs})
    if config_part is None or source_part is None or inputs_part is None:
        return None
    return prefect_hash(config_part, source_part, inputs_part)


def cached_result(exp_dir: str | Path, key: str) -> dict[str, Any] | None:
    """The result a stage task stored under `key` (its paths and digests), or None if there is none.

    Prefect's record is JSON: `metadata` (its expiration among it) and `result`, the task's return
    value pickled by cloudpickle and base64-encoded; a plain dict of strings, which pickle reads.
    """
    path = Path(exp_dir) / CACHE_DIR / key
    try:
        record = json.loads(path.read_text())
        metadata = record["metadata"]
        if metadata.get("serializer", {}).get("type") != "pickle":
            return None
        expiration = metadata.get("expiration")
        if expiration and datetime.fromisoformat(expiration) <= datetime.now(UTC):
            return None
        result = pickle.loads(base64.b64decode(record["result"]))
    except (OSError, ValueError, KeyError, TypeError, AttributeError, pickle.UnpicklingError):
        return None
    return result if isinstance(result, dict) and isinstance(result.get("digests"), dict) else None


@dataclass
class CacheCheck:
    """What the check found for one stage: its key, its inputs' digests, its result if still valid."""

    stage: str
    key: str | None
    inputs: dict[str, str | None]
    result: dict[str, Any] | None = None
    why: str = field(default="")

    @property
    def hit(self) -> bool:
        """Whether the stage would come from its cache with its artifacts as recorded."""
        return self.result is not None


def check_cache(config: ExperimentConfig, exp_dir: Path, plans: list[StagePlan]) -> dict[str, CacheCheck]:
    """Which of a run's stages come from their cache, in order, until the first one that must run.

    A stage after one that runs is not checked (its inputs are not made yet): only the stages
    before it are in the answer, with the forced or stale one itself (`hit` False). Skipped stages
    are left out. Every planned stage is a hit exactly when nothing needs to run.
    """
    checks: dict[str, CacheCheck] = {}
    for plan in plans:
        if plan.action == "skip":
            continue
        inputs = current_digests(exp_dir, stage_spec(plan.stage).reads)
        check = CacheCheck(plan.stage, None, inputs)
        checks[plan.stage] = check
        if plan.action == "force":
            check.why = plan.reason
            break
        check.key = stage_cache_key(config, str(exp_dir), plan.stage, inputs)
        result = cached_result(exp_dir, check.key) if check.key else None
        if (
            result is None
            or missing_outputs(exp_dir, plan.stage)
            or stale_outputs(exp_dir, result["digests"])
        ):
            check.why = "no valid cache record"
            break
        check.result = result
    return checks
