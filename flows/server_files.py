"""The project server's files in PREFECT_HOME: its state, the start lock, the lease runs hold, its log.

- `capreq-server.json`: its PID, URL and whether it answers yet (written by the run that starts it,
  then by the server);
- `capreq-server.lock`: held (flock) while a run picks or starts the server, and by a stopping server
  until it is gone, so two runs never start two servers on one database;
- `capreq-server.lease`: every run using the server holds a shared flock on it; the server is idle
  when it can take it exclusively;
- `capreq-server.log`: the server's own output, kept under `LOG_CAP_BYTES` (the older part moves to
  `capreq-server.log.1`, replacing the one before).

Standard library only: `capreq run` reads them before it imports anything heavy, and so does the
server process before it imports Prefect.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import urllib.error
import urllib.request
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import IO

from capreq.errors import CapreqError

HOST = "127.0.0.1"
IDLE_ENV = "CAPREQ_SERVER_IDLE_MINUTES"
DEFAULT_IDLE_MINUTES = 30.0
STATE_FILE = "capreq-server.json"
LOCK_FILE = "capreq-server.lock"
LEASE_FILE = "capreq-server.lease"
LOG_FILE = "capreq-server.log"
LOG_CAP_BYTES = 5 * 1024 * 1024  # a server that logs an error per request for days stays this small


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
    write_json_atomic(home / STATE_FILE, asdict(state))


def write_json_atomic(path: Path, document: object) -> None:
    """Write `document` as JSON through a temporary file renamed over `path`."""
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_text(json.dumps(document, indent=2, sort_keys=True) + "\n")
    os.replace(temporary, path)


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


def answers_soon(url: str) -> bool:
    """Whether the API answers within a few tries: a busy server on a loaded machine is not a dead one."""
    return any(answers(url, timeout_s=5.0) for _ in range(3))


def free_port() -> int:
    """A free TCP port on the loopback interface."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((HOST, 0))
        return int(sock.getsockname()[1])


@contextlib.contextmanager
def flocked(path: Path, mode: int) -> Iterator[IO[bytes]]:
    """Hold an flock on `path` (created if needed) for the block."""
    with path.open("ab") as handle:
        fcntl.flock(handle, mode)
        yield handle


def start_lock(home: Path) -> Path:
    """The start lock's path (PREFECT_HOME made if needed)."""
    home.mkdir(parents=True, exist_ok=True)
    return home / LOCK_FILE


def lease_is_free(home: Path) -> bool:
    """Whether no run holds the lease (an exclusive flock can be taken, and is let go at once)."""
    with (home / LEASE_FILE).open("ab") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
    return True


def rotate_log(path: Path, cap_bytes: int = LOG_CAP_BYTES) -> bool:
    """Move a log past `cap_bytes` to `<name>.1` (replacing the previous one); whether it moved."""
    try:
        if path.stat().st_size <= cap_bytes:
            return False
    except FileNotFoundError:
        return False
    os.replace(path, path.with_name(path.name + ".1"))
    return True
