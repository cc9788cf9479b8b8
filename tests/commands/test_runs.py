"""`capreq runs`: every run readable on an 80-column terminal; a run file of the wrong shape is named."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from capreq.cli import app
from capreq.pipeline import RunSummary, StageRecord
from tests.helpers import raw_config

STAGES = ("sample", "simulate", "label", "learn", "allocate", "execute")


def kept_runs(tmp_path: Path) -> Path:
    """A config whose experiment keeps two full runs; returns the config."""
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(raw_config(data_dir=str(tmp_path / "data"))))
    for day, overrides in (
        (10, {"learning.alpha_a": 0.5}),
        (11, {"labeling.rule": "wilson", "sim.trials": 3}),
    ):
        summary = RunSummary(experiment="tiny", overrides=overrides, total_s=2.0)
        summary.begin(f"202612{day}T183012Z")
        for stage in STAGES:
            summary.add(StageRecord(stage, "ran", 1.0))
        summary.headline = {"training_error": 0.05, "objective": 1557.41, "makespan_s": 386.7, "met": "5/5"}
        summary.write(tmp_path / "data" / "tiny")
    return config


@pytest.mark.parametrize("columns", [80, 200])
def test_every_cell_is_printed_whole_at_any_width(tmp_path: Path, columns: int) -> None:
    run = CliRunner().invoke(app, ["runs", str(kept_runs(tmp_path))], env={"COLUMNS": str(columns)})
    assert run.exit_code == 0, run.output
    lines = [line for line in run.output.splitlines() if not line.strip().startswith("runs of")]  # a path
    assert max(len(line.rstrip()) for line in lines) <= columns
    for whole in (
        "20261210T183012Z",
        "20261211T183012Z",
        "--set learning.alpha_a=0.5",
        "--set labeling.rule=wilson --set sim.trials=3",
        ",".join(STAGES),
        "1557.41",
        "5/5",
    ):
        assert whole in run.output, (whole, run.output)
    assert "…" not in run.output


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ([1, 2], "a JSON list, not a run summary object"),
        ({"stamp": "x", "stages": "learn"}, "stages should be a list of {stage, status} objects"),
        ({"stamp": "x", "headline": [1]}, "headline should be an object"),
        ({"stamp": "x", "total_s": "fast"}, "total_s should be a number, got 'fast'"),
        ({"stamp": "x", "headline": {"training_error": "low"}}, "headline.training_error should be a number"),
    ],
)
def test_a_run_file_of_the_wrong_shape_is_named_in_one_line(
    tmp_path: Path, content: object, message: str
) -> None:
    config = kept_runs(tmp_path)
    odd = tmp_path / "data" / "tiny" / "runs" / "odd.json"
    odd.write_text(json.dumps(content))
    run = CliRunner().invoke(app, ["runs", str(config)])
    assert run.exit_code == 2, run.output
    text = " ".join(run.output.split())
    assert text.startswith(f"error: {odd}: ") and message in text and "move it out of the folder" in text


def test_a_torn_run_file_is_passed_over(tmp_path: Path) -> None:
    config = kept_runs(tmp_path)
    (tmp_path / "data" / "tiny" / "runs" / "torn.json").write_text('{"stamp": ')
    run = CliRunner().invoke(app, ["runs", str(config)], env={"COLUMNS": "200"})
    assert run.exit_code == 0 and "20261211T183012Z" in run.output
