"""Prefect tasks: one per stage. Each reads its inputs, calls capreq, writes its artifact atomically
under data/<experiment>/ and returns its paths and content digests (see capreq.pipeline)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from capreq.environment import offline_environment

offline_environment()  # before Prefect is imported by any task module: local and offline

# The stage modules import Prefect, so they come after the offline environment is set.
from prefect import Task  # noqa: E402

from capreq.errors import ConfigError  # noqa: E402
from tasks import allocate, execute, label, learn, sample, simulate, visualize  # noqa: E402

# Stage name -> its Prefect task, in pipeline order (capreq.pipeline.STAGES).
STAGE_TASKS: Mapping[str, Task[..., dict[str, Any]]] = {
    "sample": sample.sample,
    "simulate": simulate.simulate,
    "label": label.label,
    "learn": learn.learn,
    "allocate": allocate.allocate,
    "execute": execute.execute,
    "visualize": visualize.visualize,
}


def stage_task(stage: str) -> Task[..., dict[str, Any]]:
    """The Prefect task of a pipeline stage; a ConfigError naming the stages for an unknown one."""
    try:
        return STAGE_TASKS[stage]
    except KeyError:
        raise ConfigError(f"unknown stage {stage!r}; stages: {', '.join(STAGE_TASKS)}") from None
