"""The real-rig loop on configs/rig_template.yaml (no simulator fields): import -> learn -> plan."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from capreq.cli import app
from capreq.config import load_config
from capreq.pipeline import plan_run
from capreq.trials import task_space
from tests.helpers import REPO

TEMPLATE = REPO / "configs" / "rig_template.yaml"
VALID = {  # the ground truth the made-up rig trials follow (as in docs/rig.md)
    "survey": lambda scout, carrier, lifter: 2 * scout + carrier + lifter >= 2,
    "fetch_light": lambda scout, carrier, lifter: carrier + lifter >= 2,
    "fetch_heavy": lambda scout, carrier, lifter: lifter >= 2,
}


def write_rig_trials(path: Path) -> None:
    """Five trials of every team of every task: in time when the team is valid, unfinished otherwise."""
    config = load_config(TEMPLATE)
    with path.open("w", newline="") as handle:
        out = csv.writer(handle)
        out.writerow(["task", "team", "trial", "completion_s"])
        for task in config.tasks:
            for team in task_space(config, task).enumerate():
                for trial in range(5):
                    ok = VALID[task.name](*team)
                    time = task.threshold_s * (0.6 + 0.05 * trial) if ok else ""
                    out.writerow([task.name, "-".join(map(str, team)), trial, time])


def test_import_learn_plan_with_no_simulator_fields(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # the template's data_dir is data/, relative to where capreq runs
    write_rig_trials(tmp_path / "rig.csv")
    runner = CliRunner()
    result = runner.invoke(app, ["import-trials", "rig.csv", str(TEMPLATE), "--learn"])
    assert result.exit_code == 0, result.output
    exp_dir = tmp_path / "data" / "rig_template"
    model = json.loads((exp_dir / "model.json").read_text())
    assert model["agent_types"] == ["scout", "carrier", "lifter"]
    assert "20 of 25 teams valid" in result.output
    result = runner.invoke(app, ["allocate", str(TEMPLATE)])
    assert result.exit_code == 0, result.output
    assert "plan check: ok" in result.output
    # a pipeline run keeps the imported trials and skips only the execution in the simulator
    plans = {p.stage: p.action for p in plan_run(load_config(TEMPLATE))}
    assert plans["simulate"] == "cache" and plans["execute"] == "skip"


def test_simulating_the_rig_template_names_the_missing_fields(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["simulate", str(TEMPLATE), "--set", f"data_dir={tmp_path}"])
    assert result.exit_code == 2, result.output
    assert "agent_types[scout].perception_range_m" in result.output
    assert "tasks[survey].kind" in result.output
