"""Prefect tasks: one per stage. Each reads its inputs, calls capreq, writes its artifact atomically
under data/<experiment>/ and returns its paths and content digests (see capreq.pipeline)."""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

from capreq.environment import offline_environment

offline_environment()  # before Prefect is imported by any task module: local and offline

if TYPE_CHECKING:
    from prefect import Task


def stage_task(stage: str) -> Task[..., Any]:
    """The Prefect task of a pipeline stage (module tasks.<stage>, task of the same name)."""
    return getattr(import_module(f"tasks.{stage}"), stage)
