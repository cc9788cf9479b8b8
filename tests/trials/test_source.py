"""Imported trials are recorded as such and never simulated over; simulated ones are recorded too."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from capreq.cli import app
from capreq.config import parse_config
from capreq.errors import ConfigError, DataError
from capreq.experiment import sample_and_simulate
from capreq.io import file_digest
from capreq.trials import kept_imported_trials, read_trials_source
from tasks.simulate import simulate
from tests.helpers import raw_config


def imported_experiment(tmp_path: Path) -> tuple[Path, Path, Path]:
    """A tiny config whose experiment holds trials imported with `capreq import-trials`."""
    config_path = tmp_path / "config.yaml"
    config_path.write_text(yaml.safe_dump(raw_config(data_dir=str(tmp_path / "data"))))
    rig = tmp_path / "rig.csv"
    rig.write_text(
        "task,team,trial,completion_s\n"
        "explore,1-0,0,50\nexplore,0-1,0,\npick_light,0-1,0,30\npick_light,0-2,0,20\n"
    )
    result = CliRunner().invoke(app, ["import-trials", str(rig), str(config_path)])
    assert result.exit_code == 0, result.output
    return config_path, rig, tmp_path / "data" / "tiny"


def test_import_records_the_file_and_its_digest(tmp_path: Path) -> None:
    _, rig, exp_dir = imported_experiment(tmp_path)
    record = read_trials_source(exp_dir)
    assert record is not None and record["source"] == "imported"
    assert record["file_digest"] == file_digest(rig)
    assert record["trials_digest"] == file_digest(exp_dir / "trials.parquet")


def test_the_simulate_stage_keeps_imported_trials_byte_for_byte(tmp_path: Path) -> None:
    config_path, _, exp_dir = imported_experiment(tmp_path)
    config = parse_config(yaml.safe_load(config_path.read_text()))
    before = (exp_dir / "trials.parquet").read_bytes()
    outputs = simulate.fn(config, str(exp_dir), {})
    assert (exp_dir / "trials.parquet").read_bytes() == before
    assert outputs["digests"]["trials"] == file_digest(exp_dir / "trials.parquet")
    assert not (exp_dir / "trials.d").exists()  # nothing was simulated


def test_a_run_refuses_imported_trials_that_changed_or_a_config_asking_otherwise(tmp_path: Path) -> None:
    config_path, _, exp_dir = imported_experiment(tmp_path)
    raw = yaml.safe_load(config_path.read_text())
    with pytest.raises(ConfigError, match=r"sim\.evaluator: set, but the experiment's trials were imported"):
        kept_imported_trials(parse_config({**raw, "sim": {"evaluator": "cmd: echo 1"}}), exp_dir)
    one_task = {**raw, "tasks": raw["tasks"][:1], "learning": {**raw["learning"], "requirement_mask": {}}}
    with pytest.raises(ConfigError, match=r"cover task\(s\) \['pick_light'\] the config does not define"):
        kept_imported_trials(parse_config(one_task), exp_dir)
    trials = pd.read_parquet(exp_dir / "trials.parquet")
    trials.iloc[:2].to_parquet(exp_dir / "trials.parquet")
    with pytest.raises(
        DataError,
        match=r"trials\.parquet: changed since it was imported \(the experiment.s trials were imported",
    ):
        kept_imported_trials(parse_config(raw), exp_dir)


def test_simulating_into_an_imported_experiment_is_refused(tmp_path: Path) -> None:
    config_path, _, exp_dir = imported_experiment(tmp_path)
    before = (exp_dir / "trials.parquet").read_bytes()
    result = CliRunner().invoke(app, ["simulate", str(config_path)])
    assert result.exit_code == 2, result.output
    assert "never simulates over imported trials" in result.output
    assert (exp_dir / "trials.parquet").read_bytes() == before


def test_a_simulated_experiment_records_its_source(tmp_path: Path) -> None:
    config = parse_config(raw_config(data_dir=str(tmp_path)))
    sample_and_simulate(config)
    record = read_trials_source(config.experiment_dir())
    assert record is not None and record["source"] == "simulated"
    assert kept_imported_trials(config, config.experiment_dir()) is None
