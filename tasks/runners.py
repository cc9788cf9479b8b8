"""Build the Prefect task runner a config asks for (threads, processes, or Dask)."""

from __future__ import annotations

import os

from prefect.task_runners import ProcessPoolTaskRunner, TaskRunner, ThreadPoolTaskRunner

from capreq.config import RunnerConfig

DASK_ADDRESS_ENV = "CAPREQ_DASK_ADDRESS"


def dask_address(runner: RunnerConfig) -> str | None:
    """The scheduler to use: $CAPREQ_DASK_ADDRESS, else the config's address, else None (local)."""
    return os.environ.get(DASK_ADDRESS_ENV) or runner.address


def make_task_runner(runner: RunnerConfig) -> TaskRunner:
    """A fresh task runner for `runner` (a local Dask cluster listens on 127.0.0.1 only, no dashboard)."""
    if runner.kind == "threads":
        return ThreadPoolTaskRunner(max_workers=runner.workers)
    if runner.kind == "processes":
        return ProcessPoolTaskRunner(max_workers=runner.workers)
    from prefect_dask import DaskTaskRunner

    address = dask_address(runner)
    if address:
        return DaskTaskRunner(address=address)
    return DaskTaskRunner(
        cluster_kwargs={
            "n_workers": runner.workers,
            "threads_per_worker": 1,
            "processes": True,
            "host": "127.0.0.1",
            "dashboard_address": None,
        }
    )


def batch_count(runner: RunnerConfig) -> int:
    """How many coarse batches to split the trials into for a fanned-out runner."""
    return runner.workers * runner.batches_per_worker
