"""Prefect's temporary local server, started the moment `capreq run` starts (not at the first API call).

Prefect itself starts the same server (uvicorn on 127.0.0.1, `PREFECT__SERVER_EPHEMERAL=1`, the DB in
PREFECT_HOME) lazily, so its 7-16 s start-up adds to the time it takes to import Prefect, capreq and the
flows. Starting it first lets both happen at once on a 2-core machine. Nothing is started when
PREFECT_API_URL already names a server.
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path
from types import TracebackType

from capreq.environment import prefect_environment
from capreq.errors import CapreqError
from capreq.pipeline import interrupted

HOST = "127.0.0.1"


def free_port() -> int:
    """A free TCP port on the loopback interface."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((HOST, 0))
        return int(sock.getsockname()[1])


class LocalServer:
    """Context manager: a temporary Prefect API on a free loopback port, stopped (by its PID) on exit."""

    def __init__(self, timeout_s: float | None = None) -> None:
        """Prepare; `timeout_s` defaults to PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS (else 120)."""
        self.timeout_s = timeout_s or float(
            os.environ.get("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "120")
        )
        self.process: subprocess.Popen[bytes] | None = None
        self.api_url = ""
        self.log_path = Path()

    def __enter__(self) -> LocalServer:
        """Start the server (unless PREFECT_API_URL is set) and point this process's Prefect at it."""
        if os.environ.get("PREFECT_API_URL"):
            return self
        port = free_port()
        self.api_url = f"http://{HOST}:{port}/api"
        env = {
            **os.environ,
            "PREFECT_UI_ENABLED": "0",
            "PREFECT__SERVER_EPHEMERAL": "1",
            "PREFECT__SERVER_FINAL": "1",
        }
        # A file, not a pipe: a long run's server warnings must never fill a buffer and stall it.
        home = Path(os.environ.get("PREFECT_HOME", Path.home() / ".prefect"))
        home.mkdir(parents=True, exist_ok=True)
        self.log_path = home / "capreq-server.log"
        with self.log_path.open("wb") as log:
            self.process = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "uvicorn",
                    "--factory",
                    "prefect.server.api.server:create_app",
                    "--host",
                    HOST,
                    "--port",
                    str(port),
                    "--log-level",
                    "error",
                    "--lifespan",
                    "on",
                ],
                env=env,
                stdout=log,
                stderr=log,
                # Its own session: a Ctrl-C to the run's process group must not stop the server
                # before the run has recorded where it stopped; __exit__ (or our death) stops it.
                start_new_session=True,
                preexec_fn=_die_with_parent,
            )
        os.environ["PREFECT_API_URL"] = self.api_url  # read when Prefect is imported next
        return self

    def wait_ready(self) -> None:
        """Block until the server answers /health; CapreqError with its stderr if it dies or times out."""
        if self.process is None:
            return
        deadline = time.monotonic() + self.timeout_s
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                err = self.log_path.read_text(errors="replace")[-3000:]
                raise CapreqError(
                    f"the temporary Prefect server exited ({self.process.returncode}); "
                    f"{self.log_path}:\n{err}"
                )
            try:
                with urllib.request.urlopen(f"{self.api_url}/health", timeout=2) as reply:
                    if reply.status == 200:
                        return
            except (urllib.error.URLError, ConnectionError, TimeoutError):
                pass
            time.sleep(0.1)
        raise CapreqError(
            f"the temporary Prefect server did not answer within {self.timeout_s:.0f} s "
            f"(raise PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS; log: {self.log_path})"
        )

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        """Stop the server by its PID and forget its URL."""
        if self.process is None:
            return
        # Logs and events still queued would otherwise go to a stopped server; after Ctrl-C, briefly.
        _flush_prefect(timeout_s=1.0 if interrupted() else 5.0)
        if os.environ.get("PREFECT_API_URL") == self.api_url:
            del os.environ["PREFECT_API_URL"]
        self.process.terminate()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        self.process = None


def _die_with_parent() -> None:
    """In the server's child process: get SIGTERM when `capreq run` dies, even by kill -9 (Linux)."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        pr_set_pdeathsig = 1
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)


def _flush_prefect(timeout_s: float = 5.0) -> None:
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


def main() -> None:
    """`python -m flows.local_server`: a temporary server for other processes (`capreq bench pipeline`).

    Prints the API's URL once the server answers, then serves until stdin closes (its parent closes
    the pipe or dies); Ctrl-C stops it too.
    """
    prefect_environment()
    with LocalServer() as server:
        server.wait_ready()
        print(os.environ["PREFECT_API_URL"], flush=True)
        with contextlib.suppress(KeyboardInterrupt):
            sys.stdin.read()


if __name__ == "__main__":
    main()
