"""Ctrl-C for the commands that run trials: stop the worker processes at once, then unwind.

Without this, SIGINT reaches the sweep's pool workers too; a worker catches it as a job's exception and
takes the next job, and the pool's shutdown waits for every queued trial. Here the first SIGINT (or
SIGTERM) kills the direct children that share this process's group (the pool workers, a local Dask
cluster; the project's Prefect server has its own session, outlives the run and is never signalled),
then raises KeyboardInterrupt in the main thread. Forked workers inherit the handler and
exit quietly, so no worker prints a traceback. A second signal exits at once.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any

_state = {"interrupted": False}


def interrupted() -> bool:
    """Whether this process got the stopping signal (an error raised afterwards is part of the stop)."""
    return _state["interrupted"]


def child_processes(pid: int | None = None, *, same_group: bool = False) -> list[int]:
    """PIDs of the direct children of `pid` (default: this process), only those in its process group
    with `same_group` (Linux /proc; elsewhere none are found).

    Examples
    --------
    >>> import subprocess, sys
    >>> child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(5)"])
    >>> child.pid in child_processes(), process_running(child.pid)
    (True, True)
    >>> child.kill(); _ = child.wait()
    >>> process_running(child.pid)
    False
    """
    pid = os.getpid() if pid is None else pid
    group = os.getpgid(pid) if same_group else None
    found = []
    for entry in Path("/proc").glob("[0-9]*"):
        try:
            # /proc/PID/stat: "pid (comm) state ppid pgrp ..."; comm may hold spaces, so split after ')'
            fields = entry.joinpath("stat").read_text().rpartition(")")[2].split()
        except OSError:
            continue  # the process ended while we looked
        if int(fields[1]) == pid and (group is None or int(fields[2]) == group):
            found.append(int(entry.name))
    return found


def group_children(pid: int | None = None) -> list[int]:
    """PIDs of the direct children of `pid` (default: this process) in its process group."""
    return child_processes(pid, same_group=True)


def process_running(pid: int) -> bool:
    """Whether a process exists and has not exited (a zombie has exited; Linux /proc)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def finished_trials(trials_dir: Path) -> int:
    """How many finished trials a stopped sweep left in `trials_dir` (one JSON row each; 0 without it).

    Examples
    --------
    >>> finished_trials(Path("no/such/trials.d"))
    0
    """
    return sum(1 for _ in trials_dir.rglob("*.json")) if trials_dir.is_dir() else 0


def kill_children(sig: int = signal.SIGKILL) -> list[int]:
    """Send `sig` to the direct children in this process group (not multiprocessing's resource
    tracker: killed, it is relaunched empty and every Dask worker's exit prints a KeyError traceback;
    it ends by itself with this process); the PIDs signalled."""
    pids = group_children() if sys.platform.startswith("linux") else []
    pids = [pid for pid in pids if not _resource_tracker(pid)]
    for child in pids:
        with contextlib.suppress(ProcessLookupError):  # it ended meanwhile
            os.kill(child, sig)
    return pids


def _resource_tracker(pid: int) -> bool:
    """Whether a process is multiprocessing's resource tracker (its command line says so)."""
    try:
        return b"multiprocessing.resource_tracker" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


class StopOnSignal:
    """Context manager: SIGINT and SIGTERM stop the run's workers and raise KeyboardInterrupt.

    Examples
    --------
    >>> with StopOnSignal():
    ...     pass  # the pipeline runs here
    >>> interrupted()
    False
    """

    def __init__(self) -> None:
        """Remember nothing yet; the handlers are installed on entry (main thread only)."""
        self.owner = os.getpid()
        self.previous: dict[int, Any] = {}

    def __enter__(self) -> StopOnSignal:
        """Install the handlers (and forget an earlier run's stop)."""
        _state["interrupted"] = False
        self.owner = os.getpid()
        if threading.current_thread() is not threading.main_thread():
            return self  # only the main thread may set handlers (a test's CliRunner thread)
        for sig in (signal.SIGINT, signal.SIGTERM):
            self.previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        """Put the previous handlers back."""
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
        self.previous.clear()

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        """Stop the workers and unwind; in a forked worker, just exit."""
        if os.getpid() != self.owner:
            os._exit(128 + signum)  # a pool worker: its finished trials are on disk already
        kill_children()
        if _state["interrupted"]:  # a second Ctrl-C: do not wait for the clean-up
            os._exit(128 + signum)
        _state["interrupted"] = True
        raise KeyboardInterrupt
