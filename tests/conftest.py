"""Shared test set-up: keep Prefect, rerun and matplotlib local, offline and headless."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

from capreq.environment import offline_environment
from tests.helpers import REPO

_PREFECT_HOME = Path(tempfile.mkdtemp(prefix="capreq-prefect-"))
os.environ.setdefault("PREFECT_HOME", str(_PREFECT_HOME))
os.environ.setdefault("PREFECT_LOGGING_LEVEL", "WARNING")
offline_environment()  # the same defaults the CLI and the flows use


@pytest.fixture(scope="session")
def prefect_harness():
    """One Prefect test harness for the whole session (it costs ~17 s to start)."""
    from prefect.testing.utilities import prefect_test_harness

    with prefect_test_harness(server_startup_timeout=120):
        yield


@pytest.fixture()
def repo_root() -> Path:
    """The repository root."""
    return REPO
