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


def prefect_environment(verbose: bool = False) -> None:
    """The offline environment plus quiet logs for the CLI (its progress bar and summary say the rest)."""
    offline_environment()
    os.environ.setdefault("PREFECT_LOGGING_LEVEL", "INFO" if verbose else "WARNING")
    os.environ.setdefault("DASK_DISTRIBUTED__LOGGING__DISTRIBUTED", "info" if verbose else "warning")
    # Prefect warns at exit while it flushes its last events; that is not news for a user.
    logging.getLogger("EventsWorker").setLevel(logging.ERROR)
