"""The project's Prefect server as a run uses it: found or started, held in use, released.

The first `capreq run` starts the server (flows/server_process.py) and later runs share it; its files
are in PREFECT_HOME (flows/server_files.py). A dead server (its PID gone) or one that no longer
answers is replaced by the next run. With PREFECT_API_URL set, capreq uses that server and starts
nothing.
"""

from __future__ import annotations

import fcntl
import os
import sys
import time
from pathlib import Path
from types import TracebackType
from typing import IO

from capreq.errors import CapreqError
from capreq.pipeline import interrupted
from flows.server_files import (
    LEASE_FILE,
    LOG_FILE,
    ServerState,
    answers,
    flocked,
    prefect_home,
    process_alive,
    read_state,
    start_lock,
)
from flows.server_process import find_or_start


def server_status(home: Path | None = None) -> tuple[str, ServerState | None]:
    """'running', 'starting', 'not answering' or 'stopped', with the state file's contents."""
    home = home or prefect_home()
    state = read_state(home)
    if state is None or not process_alive(state.pid):
        return "stopped", None
    if answers(state.url, timeout_s=1.0):
        return "running", state
    return ("not answering" if state.ready else "starting"), state


class ProjectServer:
    """Context manager of a run: the project server's URL in PREFECT_API_URL, held in use for the block.

    Entering finds the running server or starts one (in the background: call `wait_ready` before the
    first API call, so the imports overlap its start-up); leaving flushes the logs this process still
    queues and lets the server go idle. With PREFECT_API_URL already set nothing is started or held.
    """

    def __init__(self, timeout_s: float | None = None) -> None:
        """Prepare; `timeout_s` defaults to PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS (else 120)."""
        self.timeout_s = timeout_s or float(
            os.environ.get("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "120")
        )
        self.state: ServerState | None = None
        self.started = False  # this run started the server
        self.home = prefect_home()
        self._lease: IO[bytes] | None = None

    def __enter__(self) -> ProjectServer:
        """Use (or start) the project server and point this process's Prefect at it."""
        if os.environ.get("PREFECT_API_URL"):
            return self
        with flocked(start_lock(self.home), fcntl.LOCK_EX):
            state, self.started = find_or_start(self.home)
            self._lease = (self.home / LEASE_FILE).open("ab")
            fcntl.flock(self._lease, fcntl.LOCK_SH)  # in use: the server will not stop under this run
        self.state = state
        os.environ["PREFECT_API_URL"] = state.url  # read when Prefect is imported next
        return self

    def wait_ready(self) -> None:
        """Block until the server answers; CapreqError with its log if it dies or times out."""
        if self.state is None:
            return
        deadline = time.monotonic() + self.timeout_s
        while time.monotonic() < deadline:
            if answers(self.state.url, timeout_s=2.0):
                return
            if not process_alive(self.state.pid):
                log = (self.home / LOG_FILE).read_text(errors="replace")[-3000:]
                raise CapreqError(f"the Prefect server exited; {self.home / LOG_FILE}:\n{log}")
            time.sleep(0.05)
        raise CapreqError(
            f"the Prefect server did not answer within {self.timeout_s:.0f} s "
            f"(raise PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS; log: {self.home / LOG_FILE})"
        )

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        """Send what Prefect still queues, then release the server (it keeps running)."""
        if self.state is None:
            return
        flush_prefect(timeout_s=1.0 if interrupted() else 5.0)
        if os.environ.get("PREFECT_API_URL") == self.state.url:
            del os.environ["PREFECT_API_URL"]
        if self._lease is not None:
            self._lease.close()  # drops the shared flock
            self._lease = None
        self.state = None


def flush_prefect(timeout_s: float = 5.0) -> None:
    """Send the run logs and events Prefect still queues in this process."""
    if "prefect" not in sys.modules:
        return
    try:
        from prefect.events.worker import EventsWorker
        from prefect.logging.handlers import APILogWorker

        APILogWorker.drain_all(timeout=timeout_s)
        EventsWorker.drain_all(timeout=timeout_s)
    except Exception:  # flushing is best effort; the run's result is already on disk
        pass
