"""The trials-area commands on a tiny config: simulate, casestudy, calibrate, bench sim."""

from __future__ import annotations

import json
from pathlib import Path

import yaml
from typer.testing import CliRunner

from capreq.cli import app


def tiny_config(tmp_path: Path) -> Path:
    """A two-type, two-task experiment whose trials take milliseconds."""
    raw = {
        "experiment": "tiny",
        "seed": 2,
        "data_dir": str(tmp_path / "data"),
        "agent_types": [
            {"name": "scout", "speed_mps": 0.6, "perception_range_m": 1.5},
            {
                "name": "arm",
                "speed_mps": 0.6,
                "perception_range_m": 1.0,
                "manipulation": "light",
                "pick_time_s": {"light": 2.0},
            },
        ],
        "tasks": [
            {"name": "look", "kind": "explore", "threshold_s": 40},
            {"name": "fetch", "kind": "find_and_pick", "threshold_s": 40, "required_any": [["arm"]]},
        ],
        "sampling": {"max_per_type": 2, "max_team_size": 3},
        "sim": {"trials": 2, "region_m": 3.0, "time_cap_s": 200, "workers": 1},
        "learning": {
            "capabilities": ["P", "M"],
            "capability_mask": {"P": ["scout", "arm"], "M": ["arm"]},
            "requirement_mask": {"look": ["P"], "fetch": ["P", "M"]},
        },
    }
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_simulate_then_casestudy(tmp_path: Path) -> None:
    config = tiny_config(tmp_path)
    runner = CliRunner()
    done = runner.invoke(app, ["simulate", str(config), "--no-logs"])
    assert done.exit_code == 0, done.output
    exp = tmp_path / "data" / "tiny"
    assert (exp / "teams.parquet").exists() and (exp / "trials.parquet").exists()
    assert "look" in done.output and "fetch" in done.output
    study = runner.invoke(app, ["casestudy", str(config), "--logs"])
    assert study.exit_code == 0, study.output
    assert "Learned capabilities" in study.output and "Learned requirements" in study.output
    assert any(exp.joinpath("traces").rglob("*.mcap"))
    assert json.loads((exp / "model.json").read_text())["capabilities"] == ["P", "M"]


def test_calibrate_prints_thresholds(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["calibrate", str(tiny_config(tmp_path))])
    assert result.exit_code == 0, result.output
    assert "suggested thresholds" in result.output
    saved = json.loads((tmp_path / "data/tiny/calibration/calibration.json").read_text())
    assert set(saved["thresholds"]) == {"look", "fetch"}


def test_bad_config_is_a_named_error(tmp_path: Path) -> None:
    path = tiny_config(tmp_path)
    raw = yaml.safe_load(path.read_text())
    raw["tasks"][0]["kind"] = "juggle"
    path.write_text(yaml.safe_dump(raw))
    result = CliRunner().invoke(app, ["simulate", str(path)])
    assert result.exit_code == 2 and "tasks.0.kind" in result.output


def test_bench_sim_writes_json(tmp_path: Path) -> None:
    out = tmp_path / "sim.json"
    result = CliRunner().invoke(
        app, ["bench", "sim", str(tiny_config(tmp_path)), "--n-trials", "4", "--no-sweep", "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    numbers = json.loads(out.read_text())
    assert numbers["n_trials"] == 4 and numbers["bytes_per_trial_mean"] > 0
    assert "trials/s" in result.output
