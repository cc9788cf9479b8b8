"""Build the Prefect task runner a config asks for (threads, processes, or Dask)."""

from __future__ import annotations

import os

from prefect.task_runners import ProcessPoolTaskRunner, TaskRunner, ThreadPoolTaskRunner

from capreq.config import RunnerConfig

DASK_ADDRESS_ENV = "CAPREQ_DASK_ADDRESS"
DASK_DASHBOARD_ENV = "CAPREQ_DASK_DASHBOARD"  # e.g. 127.0.0.1:8787: a local cluster's dashboard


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
    return DaskTaskRunner(cluster_kwargs=local_cluster_kwargs(runner))


def local_cluster_kwargs(runner: RunnerConfig) -> dict[str, object]:
    """LocalCluster options: `workers` processes on 127.0.0.1, a dashboard only when asked for.

    A Dask scheduler always serves HTTP (health, metrics); given no address it takes port 8787
    and, with bokeh installed, the dashboard. Without $CAPREQ_DASK_DASHBOARD it gets a free
    loopback port and no dashboard routes.
    """
    dashboard = os.environ.get(DASK_DASHBOARD_ENV)
    return {
        "n_workers": runner.workers,
        "threads_per_worker": 1,
        "processes": True,
        "host": "127.0.0.1",
        "dashboard_address": dashboard or "127.0.0.1:0",
        "scheduler_kwargs": {"dashboard": bool(dashboard)},
    }


def runner_label(runner: RunnerConfig, scheduler: str | None = None) -> str:
    """What the summary says about the runner, e.g. 'dask, scheduler tcp://127.0.0.1:8786'."""
    if runner.kind == "dask":
        where = scheduler or dask_address(runner) or "a local cluster"
        local = "" if dask_address(runner) else f" (local cluster of {runner.workers} workers)"
        return f"dask, scheduler {where}{local}"
    if runner.kind == "processes":
        return f"processes ({runner.workers} workers)"
    return "threads"


def batch_count(runner: RunnerConfig) -> int:
    """How many coarse batches to split the trials into for a fanned-out runner."""
    return runner.workers * runner.batches_per_worker
