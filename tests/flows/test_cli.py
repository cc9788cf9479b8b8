"""What `capreq run` shows, and its early errors (no Prefect server is started for a bad command)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml
from rich.console import Console
from typer.testing import CliRunner

from capreq.io import write_json
from capreq.pipeline import RunSummary, StageRecord
from flows.app import app
from flows.console import StageProgress, print_summary, print_where_to_look
from tests.helpers import raw_config


def test_summary_table_shows_status_time_artifact_and_error() -> None:
    console = Console(record=True, width=120)
    summary = RunSummary(
        [
            StageRecord("simulate", "cached", 0.12, "/data/tiny/trials.parquet"),
            StageRecord("sample", "ran", 1.5, "/data/tiny/teams.parquet", "not made yet"),
            StageRecord("learn", "failed", 0.0, "", "DataError: " + "x" * 80),
        ],
        experiment="tiny",
        total_s=3.25,
        experiment_dir=Path("/data/tiny"),
        error="DataError: task 'pick' has no valid team",
    )
    print_summary(summary, console)
    text = console.export_text()
    lines = [line for line in text.splitlines() if "│" in line]
    assert [line.split("│")[1].strip() for line in lines] == ["sample", "simulate", "learn"]
    assert "ran" in lines[0] and "1.5 s" in lines[0] and "teams.parquet" in lines[0]
    assert "cached" in lines[1] and "trials.parquet" in lines[1]
    assert "…" in lines[2]  # long notes are cut; the full error follows the table
    assert "error: DataError: task 'pick' has no valid team" in text and "total 3.2 s" in text


def test_progress_hook_draws_a_bar_only_for_counted_stages() -> None:
    console = Console(record=True, width=100, force_terminal=False)
    display = StageProgress(3, console=console)
    with display:
        display.update("sample", 0, 0)
        display.update("simulate", 0, 0)
        display.update("simulate", 5, 20)
        display.update("simulate", 20, 20)
        display.update("label", 0, 0)
    assert list(display.bars) == ["simulate"]
    task = display.progress.tasks[display.bars["simulate"]]
    assert (task.completed, task.total) == (20, 20)
    assert display.seen == ["sample", "simulate", "label"]


def test_run_rejects_bad_stage_and_missing_config_before_prefect(tmp_path: Path) -> None:
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(raw_config(data_dir=str(tmp_path / "data"))))
    runner = CliRunner()
    bad_stage = runner.invoke(app, ["run", str(config), "--from", "lern"])
    assert bad_stage.exit_code == 2 and "unknown stage 'lern'" in bad_stage.output
    both = runner.invoke(app, ["run", str(config), "--from", "learn", "--only", "label"])
    assert both.exit_code == 2 and "exclude each other" in both.output
    bad_set = runner.invoke(app, ["run", str(config), "--set", "learning.alpha_b=-1"])
    assert bad_set.exit_code == 2 and "learning.alpha_b" in bad_set.output
    missing = runner.invoke(app, ["run", str(tmp_path / "nope.yaml")])
    assert missing.exit_code == 2 and "config file not found" in missing.output
    assert not (tmp_path / "data").exists()  # nothing ran


def test_results_show_learned_matrices_and_the_executed_plan(tmp_path: Path) -> None:

    from flows.console import print_results

    pd.DataFrame(
        {"capability": ["P", "P"], "agent_type": ["scout", "lifter"], "value": [0.25, 0.75]}
    ).to_parquet(tmp_path / "capabilities.parquet")
    pd.DataFrame({"task": ["explore"], "capability": ["P"], "value": [1.5]}).to_parquet(
        tmp_path / "requirements.parquet"
    )
    write_json(
        {"status": "optimal", "objective": 12.345, "makespan": 99.0, "routes": [[0, [1, 0, 2]]]},
        tmp_path / "allocation_report.json",
    )
    write_json({"mission_s": 101.25, "n_met": 1, "n_tasks": 1}, tmp_path / "execution_report.json")
    console = Console(record=True, width=140)
    print_results(tmp_path, console, {"learn", "allocate", "execute"})
    text = console.export_text()
    assert "scout" in text and "0.25" in text and "0.75" in text and "1.50" in text
    assert "plan: optimal, objective 12.3, planned makespan 99.0 s, 1 agents" in text
    assert "mission 101.2 s, 1/1 thresholds met" in text or "mission 101.3 s" in text
    quiet = Console(record=True, width=140)
    print_results(tmp_path, quiet, {"label"})  # an --only label run shows no stale model
    assert quiet.export_text().strip() == ""


@pytest.mark.integration
def test_capreq_run_end_to_end_starts_the_project_server(tmp_path: Path, project_home: Path) -> None:

    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(raw_config(data_dir="data")))
    env = {k: v for k, v in os.environ.items() if k not in ("PREFECT_API_URL", "PREFECT_HOME")}
    proc = subprocess.run(
        [str(Path(sys.executable).parent / "capreq"), "run", str(config), "--no-progress"],
        cwd=tmp_path,
        env={**env, "COLUMNS": "140"},
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    out = proc.stdout
    for stage in ("sample", "simulate", "label", "learn", "visualize"):
        assert any(
            line.split("│")[1].strip() == stage and "ran" in line
            for line in out.splitlines()
            if line.count("│") > 2
        ), stage
    assert "learned A (capability x agent type) and b (capability x task)" in out
    assert (project_home / "capreq-server.json").is_file()  # PREFECT_HOME defaults to the working dir
    assert (tmp_path / "data" / "tiny" / "recordings" / "model.rrd").is_file()


def test_the_closing_lines_say_where_to_look(tmp_path: Path) -> None:
    (tmp_path / "report").mkdir()
    (tmp_path / "report" / "plan_map.png").write_bytes(b"png")
    (tmp_path / "recordings").mkdir()
    for name in ("model.rrd", "plan.rrd"):
        (tmp_path / "recordings" / name).write_bytes(b"rrd")
    summary = RunSummary(experiment_dir=tmp_path, config_path=Path("configs/x.yaml"))
    console = Console(record=True, width=200, force_terminal=False)
    print_where_to_look(summary, console)
    text = console.export_text()
    assert "report/ (plan_map.png)" in text and "recordings/ (model.rrd, plan.rrd;" in text
    assert "capreq view plan -c configs/x.yaml --web" in text and "capreq view model" in text
    assert "capreq view trial" not in text and "capreq ui" in text and "prefect server start" not in text
    assert "capreq runs configs/x.yaml" in text
    moved = Console(record=True, width=200, force_terminal=False)
    summary.views_find_it = False
    print_where_to_look(summary, moved)
    moved_text = moved.export_text()
    assert "capreq view" not in moved_text and "plan.rrd" in moved_text


def test_capreq_runs_is_a_library_command_that_lists_the_kept_summaries(tmp_path: Path) -> None:
    from capreq.cli import app as library_app  # no Prefect: the history is read from disk

    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(raw_config(data_dir="data")))
    runner = CliRunner()
    moved = ["--set", f"data_dir={tmp_path / 'scratch'}"]
    empty = runner.invoke(library_app, ["runs", str(config), *moved])
    assert empty.exit_code == 0 and "no runs kept in" in empty.output and "scratch/tiny/runs/" in empty.output
    summary = RunSummary(experiment="tiny", only="learn", overrides={"learning.alpha_a": 0.5}, total_s=2.0)
    summary.begin("20261216T183012Z")
    summary.add(StageRecord("learn", "ran", 1.0))
    summary.write(tmp_path / "scratch" / "tiny")
    listed = runner.invoke(library_app, ["runs", str(config), *moved], env={"COLUMNS": "200"})
    assert listed.exit_code == 0, listed.output
    row = next(line for line in listed.output.splitlines() if "20261216T183012Z" in line)
    assert "--only learn --set learning.alpha_a=0.5" in row and " ok " in row and "learn" in row
    bad = runner.invoke(library_app, ["runs", str(config), "--set", "seed"])
    assert bad.exit_code == 2 and "expected key=value" in bad.output
