"""Environment defaults that keep Prefect, Dask and rerun local, offline and quiet (no Prefect import)."""

from __future__ import annotations

import logging
import os
from pathlib import Path


def offline_environment() -> None:
    """Keep Prefect, Dask and rerun local and offline unless the user chose otherwise (call before import)."""
    os.environ.setdefault("PREFECT_HOME", str(Path.cwd() / ".prefect"))
    os.environ.setdefault("DO_NOT_TRACK", "1")
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    os.environ.setdefault("PREFECT_SERVER_ALLOW_EPHEMERAL_MODE", "true")
    os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "120")
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    os.environ.setdefault("MPLBACKEND", "Agg")
    run_logs_to_api()


def run_logs_to_api() -> None:
    """Flow- and task-run logs reach the Prefect API at INFO whatever level the console shows.

    PREFECT_LOGGING_LEVEL sets the `prefect` logger, which the run loggers inherit: at WARNING their
    INFO records would be dropped before Prefect's API handler saw them. So the run loggers get INFO
    and the console handler gets PREFECT_LOGGING_LEVEL (call again after setting it; set before
    Prefect is imported; a variable you set wins).
    """
    level = os.environ.get("PREFECT_LOGGING_LEVEL", "")
    run_level = "DEBUG" if level.upper() == "DEBUG" else "INFO"
    os.environ.setdefault("PREFECT_LOGGING_LOGGERS_PREFECT_FLOW_RUNS_LEVEL", run_level)
    os.environ.setdefault("PREFECT_LOGGING_LOGGERS_PREFECT_TASK_RUNS_LEVEL", run_level)
    if level:
        os.environ.setdefault("PREFECT_LOGGING_HANDLERS_CONSOLE_LEVEL", level)


def prefect_environment(verbose: bool = False) -> None:
    """The offline environment plus quiet logs for the CLI (its progress bar and summary say the rest)."""
    offline_environment()
    os.environ.setdefault("PREFECT_LOGGING_LEVEL", "INFO" if verbose else "WARNING")
    os.environ.setdefault("DASK_DISTRIBUTED__LOGGING__DISTRIBUTED", "info" if verbose else "warning")
    run_logs_to_api()
    # Prefect warns at exit while it flushes its last events; that is not news for a user.
    logging.getLogger("EventsWorker").setLevel(logging.ERROR)
