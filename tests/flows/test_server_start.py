"""The project server's start: its log kept capped, the database set-up skipped only when it was done."""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from flows import cli, server_process
from flows.server_files import LOCK_FILE, LOG_FILE, STATE_FILE, process_alive, read_state, rotate_log
from flows.server_process import DB_STAMP_FILE, FAST_START
from tests.helpers import user_env


def test_a_log_past_its_cap_moves_to_dot_1_replacing_the_older_one(tmp_path: Path) -> None:
    log = tmp_path / "capreq-server.log"
    log.write_bytes(b"x" * 100)
    assert not rotate_log(log, cap_bytes=100) and log.stat().st_size == 100  # at the cap: kept
    (tmp_path / "capreq-server.log.1").write_bytes(b"old")
    log.write_bytes(b"y" * 101)
    assert rotate_log(log, cap_bytes=100)
    assert not log.exists() and (tmp_path / "capreq-server.log.1").read_bytes() == b"y" * 101
    assert not rotate_log(tmp_path / "missing.log", cap_bytes=1)


def _database(home: Path, revision: str | None = "80b8c25269b8", block_types: int = 3) -> None:
    """A PREFECT_HOME/prefect.db with Prefect's migration table and `block_types` block types."""
    home.mkdir(parents=True, exist_ok=True)
    with contextlib.closing(sqlite3.connect(home / "prefect.db")) as db:
        db.execute("CREATE TABLE alembic_version (version_num TEXT)")
        db.execute("CREATE TABLE block_type (id TEXT)")
        if revision is not None:
            db.execute("INSERT INTO alembic_version VALUES (?)", (revision,))
        db.executemany("INSERT INTO block_type VALUES (?)", [(str(i),) for i in range(block_types)])
        db.commit()


@pytest.fixture()
def settings_env(monkeypatch: pytest.MonkeyPatch) -> None:
    """None of the fast-start settings or a database URL set (what _fast_start may set is undone)."""
    for name in (*FAST_START, *server_process.DATABASE_URL_ENV):
        monkeypatch.delenv(name, raising=False)


@pytest.mark.usefixtures("settings_env")
def test_the_set_up_is_skipped_only_for_the_database_and_prefect_the_stamp_names(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    home = tmp_path / ".prefect"
    _database(home)
    assert not server_process._fast_start(home)  # no stamp yet: migrate and register
    stamp = server_process._db_stamp(home / "prefect.db")
    assert stamp is not None and stamp["revision"] == "80b8c25269b8" and "prefect" in stamp["packages"]
    (home / DB_STAMP_FILE).write_text(json.dumps({**stamp, "revision": "0000"}))  # migrated since
    assert not server_process._fast_start(home) and not any(os.environ.get(n) for n in FAST_START)
    (home / DB_STAMP_FILE).write_text(json.dumps({**stamp, "packages": {"prefect": "0.0"}}))  # upgraded
    assert not server_process._fast_start(home)
    (home / DB_STAMP_FILE).write_text(json.dumps(stamp))
    assert server_process._fast_start(home)
    assert all(os.environ[name] == value for name, value in FAST_START.items())
    for name in FAST_START:
        monkeypatch.delenv(name)
    monkeypatch.setenv("PREFECT_API_DATABASE_CONNECTION_URL", "postgresql+asyncpg://db/prefect")
    assert not server_process._fast_start(home)  # a database it does not know


@pytest.mark.parametrize(("revision", "block_types"), [(None, 3), ("80b8c25269b8", 0)])
def test_a_database_not_migrated_or_without_block_types_has_no_stamp(
    tmp_path: Path, revision: str | None, block_types: int
) -> None:
    _database(tmp_path, revision, block_types)
    assert server_process._db_stamp(tmp_path / "prefect.db") is None
    assert server_process._db_stamp(tmp_path / "missing.db") is None


def test_only_a_capreq_run_starts_the_server_before_the_command_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PREFECT_HOME", str(tmp_path))
    monkeypatch.setenv("PREFECT_API_URL", "http://127.0.0.1:9/api")  # a server of the user's: nothing starts
    assert cli._start_server_for(["run", "configs/x.yaml"]) is None
    monkeypatch.delenv("PREFECT_API_URL")
    for args in (["runs", "x.yaml"], ["run", "--help"], ["run", "x.yaml", "-h"], []):
        assert cli._start_server_for(args) is None
    assert not (tmp_path / STATE_FILE).exists()


@pytest.mark.integration
def test_a_run_with_bad_input_stops_the_server_it_started(tmp_path: Path, project_home: Path) -> None:
    command = [sys.executable, "-m", "flows.cli", "run", "missing.yaml", "--no-progress"]
    done = subprocess.run(command, cwd=tmp_path, env=user_env(), capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "missing.yaml" in done.stderr and "Traceback" not in done.stderr
    assert (project_home / LOG_FILE).exists()  # a server was started, before the config was read
    deadline = time.monotonic() + 300
    while not _stopped(project_home):  # a stopping server holds the start lock until it has exited
        assert time.monotonic() < deadline, "the server of a failed run still runs"
        time.sleep(0.2)


def _stopped(home: Path) -> bool:
    """Whether no server runs on `home` (checked under its start lock, so none is half stopped)."""
    with (home / LOCK_FILE).open("ab") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        state = read_state(home)
        return state is None or not process_alive(state.pid)


def test_the_server_writes_on_in_a_new_log_once_its_log_passes_the_cap(tmp_path: Path) -> None:
    log = tmp_path / "capreq-server.log"
    code = (
        "import os, sys\n"
        "from pathlib import Path\n"
        "from flows.server_process import cap_own_log\n"
        "log = Path(sys.argv[1])\n"
        "print('x' * 200, flush=True)\n"
        "cap_own_log(log, cap_bytes=100)\n"
        "print('after', flush=True)\n"
        "print('and its errors', file=sys.stderr, flush=True)\n"
    )
    with log.open("ab") as out:  # as flows.server_process.launch starts it: stdout and stderr in the log
        subprocess.run([sys.executable, "-c", code, str(log)], stdout=out, stderr=out, check=True, timeout=60)
    assert (tmp_path / "capreq-server.log.1").read_text() == "x" * 200 + "\n"
    assert log.read_text() == "after\nand its errors\n"
