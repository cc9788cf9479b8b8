"""The project's Prefect server: started by the first `capreq run`, shared by later ones, stopped when idle.

It runs in a process of its own session (`python -m flows.server`, uvicorn on 127.0.0.1, the API only,
offline, the database in PREFECT_HOME), so a Ctrl-C of a run never reaches it; it stops itself once no
run has used it for `CAPREQ_SERVER_IDLE_MINUTES` (default 30), or on `capreq server stop`, and in both
cases only when no run is using it. Its files sit in PREFECT_HOME:

- `capreq-server.json`: its PID, URL and whether it answers yet (written by the run that starts it,
  then by the server);
- `capreq-server.lock`: held (flock) while a run picks or starts the server, and by a stopping server
  until it is gone, so two runs never start two servers on one database;
- `capreq-server.lease`: every run using the server holds a shared flock on it; the server is idle
  when it can take it exclusively;
- `capreq-server.log`: the server's own output.

A dead server (its PID gone) or one that no longer answers is replaced by the next run. With
PREFECT_API_URL set, capreq uses that server and starts nothing.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from capreq.environment import prefect_environment
from capreq.errors import CapreqError
from capreq.io import write_json
from capreq.pipeline import interrupted

HOST = "127.0.0.1"
IDLE_ENV = "CAPREQ_SERVER_IDLE_MINUTES"
DEFAULT_IDLE_MINUTES = 30.0
STATE_FILE = "capreq-server.json"
LOCK_FILE = "capreq-server.lock"
LEASE_FILE = "capreq-server.lease"
LOG_FILE = "capreq-server.log"


@dataclass
class ServerState:
    """What `capreq-server.json` says about the project server."""

    pid: int
    url: str
    home: str
    idle_minutes: float
    started: float
    ready: bool = False
    ready_at: float = 0.0  # time.time() when it first answered: ready_at - started is its start-up


def prefect_home() -> Path:
    """This project's PREFECT_HOME (set by `capreq.environment.offline_environment`)."""
    return Path(os.environ.get("PREFECT_HOME") or Path.cwd() / ".prefect").resolve()


def idle_minutes() -> float:
    """Minutes without a run after which the server stops ($CAPREQ_SERVER_IDLE_MINUTES, default 30)."""
    raw = os.environ.get(IDLE_ENV, "")
    try:
        value = float(raw) if raw else DEFAULT_IDLE_MINUTES
    except ValueError:
        raise CapreqError(f"{IDLE_ENV}={raw!r} is not a number of minutes") from None
    if value < 0:
        raise CapreqError(f"{IDLE_ENV}={raw!r} must be 0 or more minutes")
    return value


def read_state(home: Path) -> ServerState | None:
    """The state file, or None when there is none (or it is unreadable: a server died writing it)."""
    try:
        return ServerState(**json.loads((home / STATE_FILE).read_text()))
    except (OSError, ValueError, TypeError):
        return None


def write_state(home: Path, state: ServerState) -> None:
    """Write the state file atomically (readers never see half of it)."""
    write_json(asdict(state), home / STATE_FILE)


def process_alive(pid: int) -> bool:
    """Whether a process with this PID exists (and is not a zombie)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    with contextlib.suppress(OSError):
        stat = Path(f"/proc/{pid}/stat").read_text()
        return stat.rpartition(")")[2].split()[0] != "Z"
    return True


def answers(url: str, timeout_s: float = 2.0) -> bool:
    """Whether the API at `url` answers its health check."""
    try:
        with urllib.request.urlopen(f"{url}/health", timeout=timeout_s) as reply:
            return bool(reply.status == 200)
    except (urllib.error.URLError, ConnectionError, TimeoutError, OSError):
        return False


def _answers_soon(url: str) -> bool:
    """Whether the API answers within a few tries: a busy server on a loaded machine is not a dead one."""
    return any(answers(url, timeout_s=5.0) for _ in range(3))


def free_port() -> int:
    """A free TCP port on the loopback interface."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((HOST, 0))
        return int(sock.getsockname()[1])


@contextlib.contextmanager
def _flocked(path: Path, mode: int) -> Iterator[IO[bytes]]:
    """Hold an flock on `path` (created if needed) for the block."""
    with path.open("ab") as handle:
        fcntl.flock(handle, mode)
        yield handle


def server_status(home: Path | None = None) -> tuple[str, ServerState | None]:
    """'running', 'starting', 'not answering' or 'stopped', with the state file's contents."""
    home = home or prefect_home()
    state = read_state(home)
    if state is None or not process_alive(state.pid):
        return "stopped", None
    if answers(state.url, timeout_s=1.0):
        return "running", state
    return ("not answering" if state.ready else "starting"), state


def stop_server(home: Path | None = None, timeout_s: float = 60.0) -> ServerState | None:
    """Ask the project server to stop once no run uses it and wait until it is gone; its state, or None.

    A server that does not stop within `timeout_s` (a run still uses it) is left running and
    CapreqError says so.
    """
    home = home or prefect_home()
    state = read_state(home)
    if state is None or not process_alive(state.pid):
        (home / STATE_FILE).unlink(missing_ok=True)
        return None
    os.kill(state.pid, signal.SIGTERM)
    deadline = time.monotonic() + timeout_s
    while process_alive(state.pid):
        if time.monotonic() > deadline:
            raise CapreqError(
                f"the Prefect server (pid {state.pid}) is still in use by a run after {timeout_s:.0f} s; "
                "it stops when that run ends"
            )
        time.sleep(0.1)
    return state


def _replace(home: Path, state: ServerState | None) -> ServerState:
    """Start a new server (under the start lock), first killing a previous one that stopped answering."""
    if state is not None and process_alive(state.pid):
        with contextlib.suppress(ProcessLookupError):
            os.kill(state.pid, signal.SIGKILL)  # it no longer answers: nothing it holds is worth waiting for
        while process_alive(state.pid):
            time.sleep(0.05)
    port = free_port()
    minutes = idle_minutes()
    env = {k: v for k, v in os.environ.items() if k != "PREFECT_API_URL"}
    with (home / LOG_FILE).open("ab") as log:  # a file, not a pipe: nothing must ever stall it
        process = subprocess.Popen(
            [sys.executable, "-m", "flows.server", "--port", str(port), "--idle-minutes", str(minutes)],
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=log,
            start_new_session=True,  # never in a run's process group: its Ctrl-C must not reach the server
            close_fds=True,
        )
    new = ServerState(process.pid, f"http://{HOST}:{port}/api", str(home), minutes, time.time())
    write_state(home, new)
    return new


def _start_lock(home: Path) -> Path:
    """The start lock's path (PREFECT_HOME made if needed)."""
    home.mkdir(parents=True, exist_ok=True)
    return home / LOCK_FILE


def _find_or_start(home: Path) -> tuple[ServerState, bool]:
    """The server that runs (or is starting), else a new one; whether it is new. Hold the start lock."""
    state = read_state(home)
    usable = state is not None and process_alive(state.pid)
    if usable and state is not None and state.ready and not _answers_soon(state.url):
        usable = False  # up but deaf (crashed inside, or hung): replaced
    if usable and state is not None:
        return state, False
    return _replace(home, state), True


def start_in_background() -> None:
    """Start the project server now if none runs, without waiting for it (nothing with PREFECT_API_URL).

    `capreq run` calls it first thing, so the server's start-up overlaps reading the config and the
    cache; the run then finds it as any later run does.
    """
    if os.environ.get("PREFECT_API_URL"):
        return
    home = prefect_home()
    with _flocked(_start_lock(home), fcntl.LOCK_EX):
        _find_or_start(home)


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
        with _flocked(_start_lock(self.home), fcntl.LOCK_EX):
            state, self.started = _find_or_start(self.home)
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


class _IdleWatch:
    """In the server process: stop uvicorn once no run holds the lease (idle long enough, or SIGTERM)."""

    def __init__(self, home: Path, server: Any, idle_s: float) -> None:
        """Watch `server` (a uvicorn.Server) for the runs of `home`."""
        self.home, self.server, self.idle_s = home, server, idle_s
        self.stop_requested = threading.Event()
        self.held: list[IO[bytes]] = []  # the locks kept until the process exits

    def on_signal(self, signum: int, frame: object) -> None:
        """SIGTERM / SIGINT: stop once no run uses the server; a second one stops at once."""
        if self.stop_requested.is_set():
            self.server.should_exit = True
        self.stop_requested.set()

    def run(self) -> None:
        """Poll the lease; mark the state ready once the server has started."""
        idle_since = time.monotonic()
        marked = False
        while not self.server.should_exit:
            if self.server.started and not marked:
                state = read_state(self.home)  # written by the run that started this process
                if state is not None and state.pid == os.getpid():
                    state.ready, state.ready_at = True, time.time()
                    write_state(self.home, state)
                    marked = True
                    idle_since = time.monotonic()  # idle from when it could first be used
            if marked and self._idle_for(idle_since) is None:
                idle_since = time.monotonic()
            if marked and self._should_stop(idle_since):
                return
            # until marked, poll often: a run that waited for the first answer may be over in a second
            self.stop_requested.wait(min(5.0, max(0.2, self.idle_s / 4)) if marked else 0.05)

    def _idle_for(self, idle_since: float) -> float | None:
        """Seconds without a run, or None while a run holds the lease."""
        with (self.home / LEASE_FILE).open("ab") as handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return None
        return time.monotonic() - idle_since

    def _should_stop(self, idle_since: float) -> bool:
        """Stop (keeping the start lock and the lease until exit) when idle long enough or asked to."""
        if not self.stop_requested.is_set() and time.monotonic() - idle_since < self.idle_s:
            return False
        lock = (self.home / LOCK_FILE).open("ab")
        fcntl.flock(lock, fcntl.LOCK_EX)  # no run picks this server while it stops
        lease = (self.home / LEASE_FILE).open("ab")
        try:
            fcntl.flock(lease, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:  # a run came in just now
            lease.close()
            lock.close()
            return False
        self.held = [lock, lease]
        state = read_state(self.home)
        if state is not None and state.pid == os.getpid():
            (self.home / STATE_FILE).unlink(missing_ok=True)
        self.server.should_exit = True
        return True


def serve(port: int, idle_s: float) -> None:
    """The server process: the Prefect API on 127.0.0.1:`port` until idle for `idle_s` or stopped."""
    prefect_environment()
    os.environ.update(PREFECT_UI_ENABLED="0", PREFECT__SERVER_EPHEMERAL="1", PREFECT__SERVER_FINAL="1")
    import uvicorn

    class _Server(uvicorn.Server):
        @contextlib.contextmanager
        def capture_signals(self) -> Iterator[None]:
            yield  # the idle watch owns SIGTERM and SIGINT: a stop waits for the runs using the server

    config = uvicorn.Config(
        "prefect.server.api.server:create_app",
        factory=True,
        host=HOST,
        port=port,
        log_level="error",
        lifespan="on",
    )
    server = _Server(config)
    watch = _IdleWatch(prefect_home(), server, idle_s)
    signal.signal(signal.SIGTERM, watch.on_signal)
    signal.signal(signal.SIGINT, watch.on_signal)
    threading.Thread(target=watch.run, name="capreq-idle-watch", daemon=True).start()
    try:
        server.run()
    finally:
        state = read_state(prefect_home())
        if state is not None and state.pid == os.getpid():
            (prefect_home() / STATE_FILE).unlink(missing_ok=True)


def main(argv: list[str] | None = None) -> None:
    """`python -m flows.server --port N --idle-minutes M` (started by `capreq run`, not by hand)."""
    parser = argparse.ArgumentParser(prog="python -m flows.server")
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--idle-minutes", type=float, default=DEFAULT_IDLE_MINUTES)
    args = parser.parse_args(argv)
    serve(args.port, args.idle_minutes * 60)


if __name__ == "__main__":
    main()
