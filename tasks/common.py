"""What every stage task shares: its cache policy, result storage, logging and the progress hook."""

from __future__ import annotations

import inspect
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ParamSpec, TypeVar

from prefect import Task
from prefect.cache_policies import INPUTS, TASK_SOURCE, CachePolicy
from prefect.context import TaskRunContext
from prefect.utilities.hashing import hash_objects

from capreq.artifacts import CACHE_DIR
from capreq.config import ExperimentConfig
from capreq.io import file_digest
from capreq.pipeline import stage_key_parts
from tasks import stage_task

ProgressHook = Callable[[str, int, int], None]  # (stage, done, total)
_progress_hooks: list[ProgressHook] = []
P = ParamSpec("P")
R = TypeVar("R")


@dataclass
class StageConfigKey(CachePolicy):
    """Cache-key part from the config sections a stage reads and its library code (not the whole config)."""

    stage: str = ""

    def compute_key(
        self, task_ctx: TaskRunContext, inputs: dict[str, Any], flow_parameters: dict[str, Any], **kwargs: Any
    ) -> str | None:
        """Hash the stage's config sections and capreq code digest."""
        config = (inputs or {}).get("config")
        if config is None:
            return None
        if not isinstance(config, ExperimentConfig):
            config = ExperimentConfig.model_validate(config)
        # TASK_SOURCE sees only the task function; its module's helpers are part of the code too.
        module = inspect.getsourcefile(task_ctx.task.fn) if task_ctx is not None else None
        module_digest = file_digest(module) if module else None
        return hash_objects(
            {**stage_key_parts(config, self.stage), "task_module": module_digest}, raise_on_failure=True
        )


def stage_policy(stage: str) -> CachePolicy:
    """The stage's cache policy: its config sections + input digests (task inputs) + task source.

    The whole config is excluded from INPUTS, so changing the learning weights leaves the trials' key alone.
    """
    return StageConfigKey(stage=stage) + (INPUTS - "config") + TASK_SOURCE


def cached_stage_task(stage: str, key: str, fallback: bool = True) -> Task[..., dict[str, Any]]:
    """A stand-in of a stage's task that Prefect answers from the cache record `key` (a Cached run).

    `key` is the stage task's own key (`tasks.cache_keys.stage_cache_key`), so the task run reads the
    record the real task wrote, without importing the stage's module or the library code it calls.
    Should the record be gone by the time Prefect looks, the stand-in runs the real stage (which
    stores its result under that same key), or, with `fallback=False`, fails.
    """

    def run_stage_code(config: ExperimentConfig, exp_dir: str, inputs: dict[str, Any]) -> dict[str, Any]:
        if not fallback:
            raise RuntimeError(f"the cache record {key} of stage {stage!r} is gone")
        return stage_task(stage).fn(config, exp_dir, inputs)

    run_stage_code.__qualname__ = f"{stage}_from_cache"
    return Task(fn=run_stage_code, name=stage, cache_key_fn=lambda *_: key, persist_result=True)


def configured(task: Task[P, R], exp_dir: str | Path, force: bool = False) -> Task[P, R]:
    """The task with its results stored under the experiment dir; `force` skips the cache lookup."""
    return task.with_options(
        result_storage=Path(exp_dir) / CACHE_DIR,  # Prefect's cache records
        persist_result=True,
        refresh_cache=force,
    )


def log(message: str) -> None:
    """Log to the Prefect run logger inside a run, to the module logger outside one (task.fn tests)."""
    try:
        from prefect import get_run_logger

        get_run_logger().info(message)
    except Exception:  # outside a run context Prefect raises MissingContextError
        logging.getLogger("capreq.tasks").info(message)


def add_progress_hook(hook: ProgressHook) -> None:
    """Register a progress callback (the CLI's rich bar)."""
    _progress_hooks.append(hook)


def remove_progress_hook(hook: ProgressHook) -> None:
    """Unregister a progress callback."""
    if hook in _progress_hooks:
        _progress_hooks.remove(hook)


def report_progress(stage: str, done: int, total: int) -> None:
    """Tell every registered hook how far a long stage is; a failing hook never stops the stage."""
    for hook in list(_progress_hooks):
        try:
            hook(stage, done, total)
        except Exception:  # display problems must not break a run
            logging.getLogger("capreq.tasks").debug("progress hook failed", exc_info=True)
