"""The project Prefect server: shared by runs, stopped when idle or asked, replaced when dead."""

from __future__ import annotations

import fcntl
import json
import os
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
import yaml

from capreq.errors import CapreqError
from flows.server import ProjectServer, server_status
from flows.server_files import LEASE_FILE, STATE_FILE, answers, process_alive, read_state
from flows.server_process import stop_server
from tests.helpers import raw_config, user_env

CAPREQ = str(Path(sys.executable).parent / "capreq")


def _capreq(cwd: Path, *args: str, **env: str) -> subprocess.CompletedProcess[str]:
    command = [CAPREQ, *args]
    proc = subprocess.run(command, cwd=cwd, env=user_env(**env), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc


def test_with_prefect_api_url_set_nothing_is_started(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PREFECT_HOME", str(tmp_path))
    monkeypatch.setenv("PREFECT_API_URL", "http://127.0.0.1:9/api")
    with ProjectServer() as server:
        server.wait_ready()  # nothing to wait for
        assert server.state is None and os.environ["PREFECT_API_URL"] == "http://127.0.0.1:9/api"
    assert not (tmp_path / STATE_FILE).exists() and server_status(tmp_path) == ("stopped", None)


@pytest.mark.integration
def test_runs_share_one_server_which_survives_ctrl_c_and_a_dead_one_is_replaced(
    tmp_path: Path, project_home: Path
) -> None:
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(raw_config(data_dir="data")))
    _capreq(tmp_path, "run", "tiny.yaml", "--no-progress")
    first = read_state(project_home)
    assert first is not None and first.ready and process_alive(first.pid) and answers(first.url)
    _capreq(tmp_path, "run", "tiny.yaml", "--only", "learn", "--no-progress")
    again = read_state(project_home)
    assert again is not None and again.pid == first.pid  # reused, not started again
    assert "running: http://127.0.0.1:" in _capreq(tmp_path, "server", "status").stdout

    # Ctrl-C of a run (its whole process group, as a terminal sends it) leaves the server alone.
    run = subprocess.Popen(
        [CAPREQ, "run", "tiny.yaml", "--from", "learn", "--no-progress"],
        cwd=tmp_path,
        env=user_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    time.sleep(3)
    os.killpg(run.pid, signal.SIGINT)
    run.communicate(timeout=120)
    assert process_alive(first.pid) and answers(first.url)

    os.kill(first.pid, signal.SIGKILL)  # a crashed server
    while process_alive(first.pid):
        time.sleep(0.05)
    _capreq(tmp_path, "run", "tiny.yaml", "--only", "label", "--no-progress")
    new = read_state(project_home)
    assert new is not None and new.pid != first.pid and answers(new.url)
    summary = json.loads((tmp_path / "data" / "tiny" / "run_summary.json").read_text())
    assert [r["status"] for r in summary["stages"] if r["stage"] == "label"] == ["ran"]


@pytest.mark.integration
def test_concurrent_starts_share_one_server_a_stop_waits_for_its_runs_and_idle_stops_it(
    tmp_path: Path, project_home: Path
) -> None:
    env = user_env(CAPREQ_SERVER_IDLE_MINUTES="10")
    start = [CAPREQ, "server", "start"]
    starts = [subprocess.Popen(start, cwd=tmp_path, env=env, stdout=subprocess.PIPE, text=True) for _ in "ab"]
    outputs = [proc.communicate(timeout=600)[0] for proc in starts]
    assert all(proc.returncode == 0 for proc in starts), outputs
    state = read_state(project_home)
    assert state is not None and all(f"(pid {state.pid})" in out for out in outputs)  # one server

    with (project_home / LEASE_FILE).open("ab") as lease:  # a run is using it
        fcntl.flock(lease, fcntl.LOCK_SH)
        with pytest.raises(CapreqError, match="still in use by a run"):
            stop_server(project_home, timeout_s=5)
        assert answers(state.url)
    _gone(state.pid)  # the run is gone: the stop asked for ends it
    assert not (project_home / STATE_FILE).exists() and server_status(project_home)[0] == "stopped"
    with pytest.raises(urllib.error.URLError):
        urllib.request.urlopen(f"{state.url}/health", timeout=2)

    _capreq(tmp_path, "server", "start", CAPREQ_SERVER_IDLE_MINUTES="0.1")  # 6 s without a run
    idle = read_state(project_home)
    assert idle is not None and idle.idle_minutes == 0.1
    _gone(idle.pid)  # by itself
    assert server_status(project_home)[0] == "stopped"


def _gone(pid: int, timeout_s: float = 120) -> None:
    """Wait until the process has exited."""
    deadline = time.monotonic() + timeout_s
    while process_alive(pid):
        assert time.monotonic() < deadline, f"pid {pid} still runs"
        time.sleep(0.2)
