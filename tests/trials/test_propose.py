"""The real-rig loop: capreq propose -> fill in results -> capreq import-trials --append, until done."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import yaml
from typer.testing import CliRunner

from capreq.cli import app
from capreq.config import example_config

RUNNER = CliRunner()


def write_config(tmp_path: Path) -> Path:
    """The example experiment with its data under tmp_path, as a YAML file."""
    config = example_config(data_dir=str(tmp_path / "data"))
    path = tmp_path / "demo.yaml"
    path.write_text(yaml.safe_dump(config.model_dump(mode="json")))
    return path


def rig(frame: pd.DataFrame) -> pd.DataFrame:
    """A deterministic rig: a team of at least two robots finishes in 1 s, a single robot never."""
    sizes = frame["team"].map(lambda team: sum(int(c) for c in team.split("-")))
    done = sizes >= 2
    return frame.assign(completed=done, completion_s=done.map({True: 1.0, False: float("nan")}))


def test_propose_and_append_until_nothing_is_left_to_learn(tmp_path: Path) -> None:
    config = write_config(tmp_path)
    proposal = tmp_path / "data" / "demo" / "proposed.csv"
    for _ in range(12):
        result = RUNNER.invoke(app, ["propose", str(config), "--n", "6"])
        assert result.exit_code == 0, result.output
        if "nothing is left to learn" in result.output:
            break
        asked = pd.read_csv(proposal, dtype={"team": str})
        assert set(asked.columns) == {"task", "team", "trial", "completed", "completion_s", "failure"}
        assert (asked["completed"] == "?").all()  # for the rig to fill in
        rig(asked).to_csv(tmp_path / "results.csv", index=False)
        result = RUNNER.invoke(app, ["import-trials", str(tmp_path / "results.csv"), str(config), "--append"])
        assert result.exit_code == 0, result.output
    else:
        raise AssertionError("propose never said nothing is left to learn")
    trials = pd.read_parquet(tmp_path / "data" / "demo" / "trials.parquet")
    teams = trials.drop_duplicates(["task", "team_id"])
    assert len(teams) < 10  # the example's 10 teams: dominance labelled some without trials
    assert not trials.duplicated(["task", "team_id", "trial"]).any()


def test_a_duplicate_or_unfilled_row_is_a_named_error_and_loses_nothing(tmp_path: Path) -> None:
    config = write_config(tmp_path)
    assert RUNNER.invoke(app, ["propose", str(config), "--n", "2"]).exit_code == 0
    proposal = tmp_path / "data" / "demo" / "proposed.csv"
    asked = pd.read_csv(proposal, dtype={"team": str})
    result = RUNNER.invoke(app, ["import-trials", str(proposal), str(config), "--append"])
    assert result.exit_code == 2 and "expected true/false, got '?'" in result.output  # unfilled
    filled = tmp_path / "filled.csv"
    rig(asked).to_csv(filled, index=False)
    assert RUNNER.invoke(app, ["import-trials", str(filled), str(config), "--append"]).exit_code == 0
    target = tmp_path / "data" / "demo" / "trials.parquet"
    before = target.read_bytes()
    result = RUNNER.invoke(app, ["import-trials", str(filled), str(config), "--append"])
    assert result.exit_code == 2 and "was imported before" in result.output and "line 2" in result.output
    assert target.read_bytes() == before
