"""Prefect tasks: one per stage. Each reads its inputs, calls capreq, writes its artifact atomically
under data/<experiment>/ and returns its paths and content digests (see capreq.pipeline).

A stage's module (and the library code it calls: the simulator, the solvers, the drawing stacks) is
imported when its task is first asked for, so a run imports only the stages that run; a stage that
comes from its cache needs none of it (tasks.cache_keys finds its result without Prefect).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from importlib import import_module
from typing import TYPE_CHECKING, Any

from capreq.environment import offline_environment
from capreq.errors import ConfigError
from capreq.pipeline import STAGES

if TYPE_CHECKING:
    from prefect import Task

offline_environment()  # before Prefect is imported by any task module: local and offline


class _StageTasks(Mapping[str, "Task[..., dict[str, Any]]"]):
    """Stage name -> its Prefect task (`tasks.<stage>.<stage>`), imported on first use, in pipeline order."""

    def __getitem__(self, stage: str) -> Task[..., dict[str, Any]]:
        if stage not in STAGES:
            raise KeyError(stage)
        return getattr(import_module(f"tasks.{stage}"), stage)

    def __iter__(self) -> Iterator[str]:
        return iter(STAGES)

    def __len__(self) -> int:
        return len(STAGES)


STAGE_TASKS: Mapping[str, Task[..., dict[str, Any]]] = _StageTasks()


def stage_task(stage: str) -> Task[..., dict[str, Any]]:
    """The Prefect task of a pipeline stage; a ConfigError naming the stages for an unknown one."""
    try:
        return STAGE_TASKS[stage]
    except KeyError:
        raise ConfigError(f"unknown stage {stage!r}; stages: {', '.join(STAGE_TASKS)}") from None
