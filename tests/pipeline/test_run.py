"""A run resolved once (`resolve_run`) and the summary a run writes (`RunSummary`), without Prefect."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from capreq.errors import ConfigError
from capreq.pipeline import SUMMARY_FILE, RunPlan, RunSummary, StageRecord, resolve_run
from tests.helpers import raw_config, tiny_config

# The keys of run_summary.json (and runs/<stamp>.json) that deployments and `capreq runs` read.
SUMMARY_KEYS = {
    "experiment",
    "from_stage",
    "headline",
    "log",
    "only",
    "overrides",
    "stages",
    "stamp",
    "started_utc",
    "total_s",
}


def test_a_run_from_a_file_applies_its_overrides_once_and_says_where_views_look(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(raw_config(data_dir="data")))
    plan = resolve_run(path, only="learn", overrides={"learning.alpha_a": 0.5})
    assert plan.config.learning.alpha_a == 0.5 and plan.experiment_dir == tmp_path / "data" / "tiny"
    assert [(p.stage, p.action) for p in plan.stages][2:5] == [
        ("label", "cache"),
        ("learn", "force"),
        ("allocate", "skip"),
    ]
    assert plan.config_path == path and plan.views_find_it
    assert plan.run_name() == "tiny --only learn --set learning.alpha_a=0.5"

    moved = resolve_run(path, overrides={"data_dir": "scratch"})
    assert moved.experiment_dir == tmp_path / "scratch" / "tiny" and not moved.views_find_it
    same = resolve_run(path, overrides={"data_dir": "data"})  # moved to where it already was
    assert same.views_find_it


def test_bad_input_fails_while_the_run_is_resolved(tmp_path: Path) -> None:
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(raw_config(data_dir=str(tmp_path / "data"))))
    with pytest.raises(ConfigError, match="unknown stage 'lern'"):
        resolve_run(path, from_stage="lern")
    with pytest.raises(ConfigError, match="exclude each other"):
        resolve_run(path, from_stage="learn", only="label")
    with pytest.raises(ConfigError, match=r"tiny\.yaml: learning\.alpha_b"):
        resolve_run(path, overrides={"learning.alpha_b": -1})
    with pytest.raises(ConfigError, match="config file not found"):
        resolve_run(tmp_path / "nope.yaml")


def test_a_run_from_parameters_resolves_like_a_deployment(tmp_path: Path) -> None:
    config = tiny_config(Path("data"))  # relative: resolved against the base (the working directory)
    plan = resolve_run(config, from_stage="learn", overrides={"data_dir": "elsewhere"}, base=tmp_path)
    assert plan.experiment_dir == tmp_path / "elsewhere" / "tiny" and plan.config_path is None
    assert not plan.views_find_it and plan.run_name() == "tiny --from learn --set data_dir=elsewhere"
    again = RunPlan.model_validate(json.loads(plan.model_dump_json()))  # what the Prefect API holds
    assert again == plan


def test_the_summary_writes_the_same_document_to_both_files(tmp_path: Path) -> None:
    plan = resolve_run(tiny_config(tmp_path), only="label", overrides={"sim.trials": 3})
    summary = plan.new_summary()
    summary.begin("20261216T183012Z")
    summary.add(StageRecord("sample", "cached", 0.1, str(tmp_path / "tiny" / "teams.parquet")))
    summary.finish(plan.experiment_dir)
    summary.error, summary.interrupted = "stopped", True  # the console's part is never written
    path = summary.write(plan.experiment_dir)
    document = json.loads(path.read_text())
    assert path.name == SUMMARY_FILE and set(document) == SUMMARY_KEYS
    assert document["only"] == "label" and document["overrides"] == {"sim.trials": 3}
    assert document["stamp"] == document["started_utc"] == "20261216T183012Z"
    assert document["stages"][0]["status"] == "cached" and document["headline"] == {}
    kept = json.loads((plan.experiment_dir / "runs" / "20261216T183012Z.json").read_text())
    assert kept == document
    ran = RunSummary(runner="threads (sim.workers 2 processes)")
    assert ran.to_json()["runner"] == "threads (sim.workers 2 processes)"
