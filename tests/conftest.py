"""Shared test set-up: keep Prefect, rerun and matplotlib local, offline and headless."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import pytest

from capreq.environment import offline_environment
from tests.helpers import REPO

# An empty Prefect home per session, whatever the shell set (a repo's .prefect would carry old runs
# and settings into the tests); removed when the session ends.
_PREFECT_HOME = Path(tempfile.mkdtemp(prefix="capreq-prefect-"))
os.environ["PREFECT_HOME"] = str(_PREFECT_HOME)
os.environ.setdefault("PREFECT_LOGGING_LEVEL", "WARNING")
offline_environment()  # the same defaults the CLI and the flows use


def pytest_unconfigure(config: pytest.Config) -> None:
    """Remove the session's Prefect home (its database and settings) at the end of the session."""
    shutil.rmtree(_PREFECT_HOME, ignore_errors=True)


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
