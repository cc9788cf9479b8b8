"""Fixtures of the flow tests: no test leaves a project Prefect server running."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from flows.server_files import process_alive, read_state


def stop_project_server(home: Path) -> None:
    """Stop the project server of `home`, if one runs: SIGTERM (it waits for no run), then SIGKILL."""
    state = read_state(home)
    if state is None or not process_alive(state.pid):
        return
    os.kill(state.pid, signal.SIGTERM)
    deadline = time.monotonic() + 60
    while process_alive(state.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    if process_alive(state.pid):
        os.kill(state.pid, signal.SIGKILL)


@pytest.fixture()
def project_home(tmp_path: Path) -> Iterator[Path]:
    """`tmp_path/.prefect`: PREFECT_HOME of a `capreq run` started in tmp_path; its server stopped after."""
    home = tmp_path / ".prefect"
    yield home
    stop_project_server(home)


@pytest.fixture(scope="session", autouse=True)
def _no_server_left_in_the_session_home() -> Iterator[None]:
    """A project server started on the session's PREFECT_HOME (tests/conftest.py) is stopped at its end."""
    yield
    stop_project_server(Path(os.environ["PREFECT_HOME"]))
