"""The project server's process: started by the first `capreq run`, stopped when idle or asked.

It runs in a session of its own (`python -m flows.server_process`: uvicorn on 127.0.0.1, Prefect's
API app in ephemeral mode, so no UI; offline; the database in PREFECT_HOME), so a Ctrl-C of a run
never reaches it; it stops itself once no run has used it for `CAPREQ_SERVER_IDLE_MINUTES`
(default 30), or on `capreq server stop`, and in both cases only when no run is using it.

Its start-up is on the path of the first run of a session, so it loads only what serving needs:
before Prefect, only the standard library and capreq's environment defaults. The garbage collector
is off until the app is up (importing Prefect's server builds hundreds of thousands of objects, none
of them garbage). When this database was already migrated and given its block types by the same
Prefect (`capreq-server-db.json`, written by the server that did it), neither step runs again: both
would only find that out and, for the block types, import every Prefect collection to do so
(prefect-dask brings Dask).
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import gc
import importlib.metadata
import json
import os
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from capreq.environment import prefect_environment
from capreq.errors import CapreqError
from flows.server_files import (
    DEFAULT_IDLE_MINUTES,
    HOST,
    LEASE_FILE,
    LOCK_FILE,
    LOG_CAP_BYTES,
    LOG_FILE,
    STATE_FILE,
    ServerState,
    answers_soon,
    flocked,
    free_port,
    idle_minutes,
    lease_is_free,
    prefect_home,
    process_alive,
    read_state,
    rotate_log,
    start_lock,
    write_json_atomic,
    write_state,
)

MODULE = "flows.server_process"  # `python -m` it: the server process
DB_STAMP_FILE = "capreq-server-db.json"
DATABASE_URL_ENV = ("PREFECT_API_DATABASE_CONNECTION_URL", "PREFECT_SERVER_DATABASE_CONNECTION_URL")
# What a database that this Prefect already migrated and gave its block types does not need again.
FAST_START = {
    "PREFECT_SERVER_DATABASE_MIGRATE_ON_START": "false",
    "PREFECT_SERVER_REGISTER_BLOCKS_ON_START": "false",
    "PREFECT_SERVER_MEMOIZE_BLOCK_AUTO_REGISTRATION": "false",
}


def launch(home: Path, previous: ServerState | None) -> ServerState:
    """Start a new server (under the start lock), first killing a previous one that stopped answering."""
    if previous is not None and process_alive(previous.pid):
        with contextlib.suppress(ProcessLookupError):
            os.kill(previous.pid, signal.SIGKILL)  # deaf: nothing it holds is worth waiting for
        while process_alive(previous.pid):
            time.sleep(0.05)
    port = free_port()
    minutes = idle_minutes()
    env = {k: v for k, v in os.environ.items() if k != "PREFECT_API_URL"}
    rotate_log(home / LOG_FILE)
    with (home / LOG_FILE).open("ab") as log:  # a file, not a pipe: nothing must ever stall it
        process = subprocess.Popen(
            [sys.executable, "-m", MODULE, "--port", str(port), "--idle-minutes", str(minutes)],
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


def find_or_start(home: Path) -> tuple[ServerState, bool]:
    """The server that runs (or is starting), else a new one; whether it is new. Hold the start lock."""
    state = read_state(home)
    usable = state is not None and process_alive(state.pid)
    if usable and state is not None and state.ready and not answers_soon(state.url):
        usable = False  # up but deaf (crashed inside, or hung): replaced
    if usable and state is not None:
        return state, False
    return launch(home, state), True


def start_in_background() -> ServerState | None:
    """Start the project server now if none runs, without waiting for it; the state if this call started it.

    `capreq run` calls it before anything else (flows/cli.py), so the server's start-up overlaps the
    run's own imports, config and cache check; the run then finds it as any later run does. With
    PREFECT_API_URL set nothing is started.
    """
    if os.environ.get("PREFECT_API_URL"):
        return None
    home = prefect_home()
    with flocked(start_lock(home), fcntl.LOCK_EX):
        state, started = find_or_start(home)
    return state if started else None


def stop_server(home: Path | None = None, timeout_s: float = 60.0) -> ServerState | None:
    """Ask the project server to stop once no run uses it and wait until it is gone; its state, or None.

    A server that does not stop within `timeout_s` (a run still uses it) is left running and
    CapreqError says so. With `timeout_s` 0 it is only asked.
    """
    home = home or prefect_home()
    state = read_state(home)
    if state is None or not process_alive(state.pid):
        (home / STATE_FILE).unlink(missing_ok=True)
        return None
    os.kill(state.pid, signal.SIGTERM)
    deadline = time.monotonic() + timeout_s
    while timeout_s and process_alive(state.pid):
        if time.monotonic() > deadline:
            raise CapreqError(
                f"the Prefect server (pid {state.pid}) is still in use by a run after {timeout_s:.0f} s; "
                "it stops when that run ends"
            )
        time.sleep(0.1)
    return state


def _database(home: Path) -> Path | None:
    """Prefect's default SQLite database in `home`, or None when the settings may name another one."""
    if any(os.environ.get(name) for name in DATABASE_URL_ENV) or (home / "profiles.toml").exists():
        return None
    return home / "prefect.db"


def _db_stamp(database: Path) -> dict[str, Any] | None:
    """Its migration revision and the Prefect (and collections) that set it up; None if not set up."""
    try:
        with contextlib.closing(sqlite3.connect(f"file:{database}?mode=ro", uri=True, timeout=5)) as db:
            revision = db.execute("SELECT version_num FROM alembic_version").fetchone()
            block_types = db.execute("SELECT count(*) FROM block_type").fetchone()
    except sqlite3.Error:  # missing, or not migrated yet
        return None
    if not revision or not block_types or not block_types[0]:
        return None
    collections = importlib.metadata.entry_points(group="prefect.collections")
    names = {"prefect"} | {point.dist.name for point in collections if point.dist is not None}
    packages = {name: importlib.metadata.version(name) for name in sorted(names)}
    return {"database": str(database), "revision": revision[0], "packages": packages}


def _fast_start(home: Path) -> bool:
    """Skip migrating and registering block types when `DB_STAMP_FILE` says this database has both."""
    database = _database(home)
    if database is None:
        return False
    stamp = _db_stamp(database)
    with contextlib.suppress(OSError, ValueError):
        if stamp is not None and stamp == _read_json(home / DB_STAMP_FILE):
            for name, value in FAST_START.items():
                os.environ.setdefault(name, value)  # a setting you made wins
            return True
    return False


def _read_json(path: Path) -> Any:
    """A JSON file's document."""
    return json.loads(path.read_text())


class _IdleWatch:
    """In the server process: stop uvicorn once no run holds the lease (idle long enough, or SIGTERM)."""

    def __init__(self, home: Path, server: Any, idle_s: float, fast: bool) -> None:
        """Watch `server` (a uvicorn.Server) for the runs of `home`; `fast`: it skipped the DB set-up."""
        self.home, self.server, self.idle_s, self.fast = home, server, idle_s, fast
        self.stop_requested = threading.Event()
        self.held: list[IO[bytes]] = []  # the locks kept until the process exits

    def on_signal(self, signum: int, frame: object) -> None:
        """SIGTERM / SIGINT: stop once no run uses the server; a second one stops at once."""
        if self.stop_requested.is_set():
            self.server.should_exit = True
        self.stop_requested.set()

    def run(self) -> None:
        """Poll the lease; mark the state ready once the server has started; keep its log capped."""
        idle_since = time.monotonic()
        marked = False
        while not self.server.should_exit:
            if self.server.started and not marked:
                self._started()
                marked, idle_since = True, time.monotonic()  # idle from when it could first be used
            if marked and not lease_is_free(self.home):
                idle_since = time.monotonic()
            if (marked or self.stop_requested.is_set()) and self._should_stop(idle_since):
                return
            if marked:
                cap_own_log(self.home / LOG_FILE)
            # until marked, poll often: a run that waited for the first answer may be over in a second
            self.stop_requested.wait(min(5.0, max(0.2, self.idle_s / 4)) if marked else 0.05)

    def _started(self) -> None:
        """The app is up: collect from here on, say so in the state file, stamp a database set up now."""
        gc.freeze()  # what start-up built lives as long as the process: no collection walks it again
        gc.enable()
        state = read_state(self.home)  # written by the run that started this process
        if state is not None and state.pid == os.getpid():
            state.ready, state.ready_at = True, time.time()
            write_state(self.home, state)
        database = _database(self.home)
        stamp = None if self.fast or database is None else _db_stamp(database)
        if stamp is not None:
            write_json_atomic(self.home / DB_STAMP_FILE, stamp)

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


def cap_own_log(log: Path, cap_bytes: int = LOG_CAP_BYTES) -> None:
    """Rotate the log this process writes to (stdout, stderr) past `cap_bytes`; write on in a new one."""
    with contextlib.suppress(OSError):
        if os.fstat(1).st_ino != log.stat().st_ino or not rotate_log(log, cap_bytes):
            return  # not writing to it (started by hand), or small enough
        fresh = os.open(log, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        os.dup2(fresh, 1)
        os.dup2(fresh, 2)
        os.close(fresh)


def serve(port: int, idle_s: float) -> None:
    """The server process: the Prefect API on 127.0.0.1:`port` until idle for `idle_s` or stopped."""
    gc.disable()  # until the app is up (_IdleWatch._started): start-up makes no garbage worth a collection
    prefect_environment()
    os.environ.update(PREFECT_UI_ENABLED="0", PREFECT__SERVER_EPHEMERAL="1", PREFECT__SERVER_FINAL="1")
    home = prefect_home()
    fast = _fast_start(home)  # before Prefect loads its settings
    import uvicorn  # heavy, and only this process serves (`capreq run` imports this module)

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
    watch = _IdleWatch(home, server, idle_s, fast)
    signal.signal(signal.SIGTERM, watch.on_signal)
    signal.signal(signal.SIGINT, watch.on_signal)
    threading.Thread(target=watch.run, name="capreq-idle-watch", daemon=True).start()
    try:
        server.run()
    finally:
        state = read_state(home)
        if state is not None and state.pid == os.getpid():
            (home / STATE_FILE).unlink(missing_ok=True)


def main(argv: list[str] | None = None) -> None:
    """`python -m flows.server_process --port N --idle-minutes M` (started by `capreq run`, not by hand)."""
    parser = argparse.ArgumentParser(prog="python -m flows.server_process")
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--idle-minutes", type=float, default=DEFAULT_IDLE_MINUTES)
    args = parser.parse_args(argv)
    serve(args.port, args.idle_minutes * 60)


if __name__ == "__main__":
    main()
