"""Stopping and guarding `capreq run`: Ctrl-C, one run per experiment, failure output, logs, history."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from rich.console import Console
from typer.testing import CliRunner

from capreq.errors import ExperimentBusyError
from capreq.pipeline import (
    LOCK_FILE,
    RunSummary,
    StageRecord,
    child_processes,
    experiment_lock,
    process_running,
    resolve_run,
)
from flows.app import app
from flows.console import print_summary
from flows.server_files import answers, read_state
from tests.helpers import own_session, raw_config, user_env, wait_for_trials

BIN = Path(sys.executable).parent


@pytest.mark.integration
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_ctrl_c_stops_workers_not_the_server_keeps_trials_and_a_second_run_is_refused(
    tmp_path: Path, project_home: Path
) -> None:
    raw = raw_config(data_dir="scratch")
    raw["sim"].update(trials=60, workers=2, region_m=6.0)  # long enough to be stopped mid-sweep
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(raw))
    env = user_env()
    command = [str(BIN / "capreq"), "run", "tiny.yaml", "--no-progress"]
    rows = tmp_path / "scratch" / "tiny" / "trials.d"
    with own_session(command, tmp_path, env) as run:
        wait_for_trials(run, rows, 4, timeout_s=600)
        server = read_state(project_home)  # started by this run, in a session of its own
        assert server is not None
        spawned = [pid for pid in child_processes(run.pid) if pid != server.pid]  # the pool workers
        assert len(spawned) >= 2

        second = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
        assert second.returncode == 2
        assert f"pid {run.pid}" in second.stderr and "in use by another capreq run" in second.stderr

        os.killpg(run.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
        out, err = run.communicate(timeout=60)
    assert run.returncode == 130, out + err
    assert "Traceback" not in out + err
    assert "interrupted during simulate" in out and "run the same command to resume" in out
    assert not [pid for pid in spawned if process_running(pid)]  # the workers are gone
    assert process_running(server.pid) and answers(server.url)  # the shared server is not
    kept = len(list(rows.rglob("*.json")))
    summary = json.loads((tmp_path / "scratch" / "tiny" / "run_summary.json").read_text())
    assert [(r["stage"], r["status"]) for r in summary["stages"]][-1] == ("simulate", "interrupted")
    assert 4 <= kept < 60 * 5 and not (tmp_path / "scratch" / "tiny" / "trials.parquet").exists()


def test_a_held_lock_names_its_pid_and_a_dead_runs_lock_is_taken_over(tmp_path: Path) -> None:
    (tmp_path / LOCK_FILE).write_text("pid 999999999: capreq run old.yaml\n")  # left by a killed run
    with experiment_lock(tmp_path):
        assert f"pid {os.getpid()}" in (tmp_path / LOCK_FILE).read_text()
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import fcntl, os, sys, time\n"
            "fd = os.open(sys.argv[1], os.O_RDWR)\n"
            "fcntl.flock(fd, fcntl.LOCK_EX)\n"
            "os.write(fd, f'pid {os.getpid()}: holder'.encode())\n"
            "print('held', flush=True)\n"
            "time.sleep(60)\n",
            str(tmp_path / LOCK_FILE),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        with pytest.raises(ExperimentBusyError, match=f"pid {holder.pid}"), experiment_lock(tmp_path):
            pass
    finally:
        holder.kill()
        holder.wait()
    with experiment_lock(tmp_path):  # free again once its holder is gone
        pass


def test_summary_prints_errors_and_notes_literally() -> None:
    console = Console(record=True, width=200)
    message = "ConfigError: requirement_mask[pick_heavy] names [MH], which no agent type has"
    summary = RunSummary(
        [StageRecord("learn", "failed", 0.1, "", message)],
        experiment="tiny",
        total_s=1.0,
        error=message,
        log="/data/tiny/runs/20261216T183012Z.log",
        runner="dask, scheduler tcp://127.0.0.1:8786",
    )
    print_summary(summary, console)
    text = console.export_text()
    assert "error: " + message in text and "requirement_mask[pick_heavy]" in text.split("error:")[0]
    assert "runs/20261216T183012Z.log" in text and "runner: dask, scheduler tcp://127.0.0.1:8786" in text


def test_capreq_ui_serves_this_projects_runs_offline(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from flows.commands import ui_invocation

    monkeypatch.setenv("PREFECT_API_URL", "http://10.0.0.5:4200/api")
    argv, env = ui_invocation("127.0.0.1", 4321)
    assert argv[1:] == ["-m", "prefect", "server", "start", "--host", "127.0.0.1", "--port", "4321"]
    assert env["PREFECT_SERVER_ANALYTICS_ENABLED"] == "false" and env["DO_NOT_TRACK"] == "1"
    assert env["PREFECT_HOME"] == os.environ["PREFECT_HOME"] and "PREFECT_API_URL" not in env
    assert "ui" in CliRunner().invoke(app, ["--help"]).output


def test_failed_stage_one_line_traceback_in_log_logs_in_api_and_history(
    tmp_path: Path, prefect_harness: None, capfd: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import FlowRunFilter, FlowRunFilterId, LogFilter, LogFilterFlowRunId
    from prefect.logging.handlers import APILogWorker
    from prefect.settings import PREFECT_API_URL

    from flows.console import run_with_progress

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("PREFECT_API_URL", str(PREFECT_API_URL.value()))  # the harness: no second server
    good = tmp_path / "tiny.yaml"
    good.write_text(yaml.safe_dump(raw_config(data_dir="data")))
    raw = raw_config(data_dir="data")
    raw["tasks"][0]["threshold_s"] = 0.001  # no team explores that fast: learn has no valid team
    bad = tmp_path / "strict.yaml"
    bad.write_text(yaml.safe_dump(raw))

    # an override no other test uses: the run is found by its name among the session's runs
    ok = run_with_progress(resolve_run(good, overrides={"learning.alpha_a": 0.375}), show_progress=False)
    assert not ok.error and {r.status for r in ok.records} <= {"ran", "skipped"}
    assert ok.config_path == good and ok.views_find_it and ok.experiment_dir == tmp_path / "data" / "tiny"
    failed = run_with_progress(resolve_run(bad), show_progress=False)
    assert failed.error.startswith("DataError: ") and not failed.interrupted
    print_summary(failed, Console(width=200))
    out, err = capfd.readouterr()
    assert "Traceback" not in out + err
    assert len([line for line in out.splitlines() if line.startswith("error: ")]) == 1
    assert "requirement_mask[explore]" in " ".join(out.split())  # printed literally, not as markup
    assert "Traceback" in Path(failed.log).read_text()  # the traceback is in the run's log

    # Every stage told Prefect's API what it read, did and wrote (PREFECT_LOGGING_LEVEL is WARNING here).
    expected = [
        f"{stage}: {what}"
        for stage in ("sample", "simulate", "label", "learn", "visualize")
        for what in ("reads", "ran")
    ]
    deadline = time.monotonic() + 60  # the API log worker sends in batches: wait for them, not a fixed time
    while True:
        APILogWorker.drain_all(timeout=10)
        with get_client(sync_client=True) as client:
            runs = client.read_flow_runs(limit=200)
            first = next(r for r in runs if r.name == "tiny --set learning.alpha_a=0.375")
            log_filter = LogFilter(flow_run_id=LogFilterFlowRunId(any_=[first.id]))
            logs, page = [], None
            while page is None or len(page) == 200:  # the API hands out at most 200 logs per call
                page = client.read_logs(log_filter=log_filter, limit=200, offset=len(logs))
                logs += page
            assert client.read_flow_runs(flow_run_filter=FlowRunFilter(id=FlowRunFilterId(any_=[first.id])))
        messages = [log.message for log in logs]
        if all(any(m.startswith(e) for m in messages) for e in expected) or time.monotonic() > deadline:
            break
        time.sleep(1)
    for stage in ("sample", "simulate", "label", "learn", "visualize"):
        assert any(m.startswith(f"{stage}: reads") for m in messages), stage
        assert any(m.startswith(f"{stage}: ran") and "wrote" in m for m in messages), stage
    assert any(m.startswith("learned A") for m in messages)  # the task's own line: what it did

    listing = CliRunner().invoke(app, ["runs", str(good)], env={"COLUMNS": "220"})
    assert listing.exit_code == 0, listing.output
    lines = [line for line in listing.output.splitlines() if re.match(r"\s*\d{8}T\d{6}Z ", line)]
    assert len(lines) == 2
    assert "--set learning.alpha_a=0.375" in lines[0] and " ok " in lines[0]
    assert "failed" in lines[1] and "sample" not in lines[1]  # sample and simulate came from cache
    assert len(list((tmp_path / "data" / "tiny" / "runs").glob("*.json"))) == 2


def test_artifact_descriptions_round_their_numbers() -> None:
    from flows.publish import execution_description, plan_description

    report = {"status": "optimal", "objective": 1557.414932, "makespan": 386.68239924883693}
    assert plan_description("x", report) == "x: plan (optimal, objective 1557.41, makespan 386.7 s)"
    executed = {"mission_s": 386.68239924883693, "n_met": 5, "n_tasks": 5}
    assert execution_description("x", executed) == "x: executed plan, mission 386.7 s, 5/5 thresholds met"
