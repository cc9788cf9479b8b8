"""The Prefect pipeline: cached stages, --from / --only reruns, deleted or edited artifacts, resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from pydantic import ValidationError

from capreq.config import apply_overrides
from capreq.errors import DataError
from capreq.pipeline import artifact_path
from tests.helpers import tiny_config


def statuses(rows: list[dict]) -> dict[str, str]:
    """stage -> ran / cached / skipped."""
    return {r["stage"]: r["status"] for r in rows}


def test_pipeline_reruns_only_what_changed(tmp_path: Path, prefect_harness: None) -> None:
    from flows.pipeline import capreq_pipeline

    config = tiny_config(tmp_path)
    exp = config.experiment_dir()
    first = statuses(capreq_pipeline(config))
    assert first == {
        "sample": "ran",
        "simulate": "ran",
        "label": "ran",
        "learn": "ran",
        "allocate": "skipped",
        "execute": "skipped",
        "visualize": "ran",
    }
    assert (exp / "recordings" / "model.rrd").exists()
    trials = pd.read_parquet(artifact_path(exp, "trials"))
    assert len(trials) == 2 * trials[["task", "team_id"]].drop_duplicates().shape[0]
    assert set(statuses(capreq_pipeline(config)).values()) == {"cached", "skipped"}

    # New learning weights: learn and what follows run again, never the trials.
    weights = {"learning.alpha_a": 0.5}
    tuned = statuses(capreq_pipeline(config, overrides=weights))
    assert tuned["simulate"] == "cached" and tuned["label"] == "cached"
    assert tuned["learn"] == "ran" and tuned["visualize"] == "ran"

    # A deleted artifact is made again; equal content leaves the next stage cached.
    artifact_path(exp, "labels").unlink()
    healed = statuses(capreq_pipeline(config, overrides=weights))
    assert healed["label"] == "ran" and healed["simulate"] == "cached" and healed["learn"] == "cached"

    # Back to the first weights: learn's cache entry is older than the files on disk, so it runs.
    back = capreq_pipeline(config)
    assert statuses(back)["learn"] == "ran" and "changed" in back[3]["note"]
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import TaskRunFilter, TaskRunFilterName

    with get_client(sync_client=True) as client:  # the UI tells the remake from the cached run
        remakes = client.read_task_runs(
            task_run_filter=TaskRunFilter(name=TaskRunFilterName(any_=["learn-remake"]))
        )
    assert remakes and all(run.state_name == "Completed" for run in remakes)

    # An edited artifact is made again too (its digest no longer matches the cached result).
    teams = artifact_path(exp, "teams")
    pd.read_parquet(teams).head(1).to_parquet(teams)
    assert statuses(capreq_pipeline(config))["sample"] == "ran"
    assert len(pd.read_parquet(teams)) > 1


def test_from_and_only_rerun_from_cached_artifacts(tmp_path: Path, prefect_harness: None) -> None:
    from flows.pipeline import capreq_pipeline

    config = tiny_config(tmp_path)
    capreq_pipeline(config)
    only = statuses(capreq_pipeline(config, only="label"))
    assert only == {
        "sample": "cached",
        "simulate": "cached",
        "label": "ran",
        "learn": "skipped",
        "allocate": "skipped",
        "execute": "skipped",
        "visualize": "skipped",
    }
    after = statuses(capreq_pipeline(config, from_stage="learn"))
    assert after["label"] == "cached" and after["learn"] == "ran" and after["visualize"] == "ran"
    summary = json.loads((config.experiment_dir() / "run_summary.json").read_text())
    assert summary["from_stage"] == "learn" and summary["stages"][3]["note"] == "--from learn"

    from prefect.client.orchestration import get_client

    with get_client(sync_client=True) as client:
        names = {run.name for run in client.read_flow_runs(limit=200)}
    assert {"tiny --only label", "tiny --from learn"} <= names  # run names tell reruns apart in the UI


def test_prefect_ui_artifacts_are_published(tmp_path: Path, prefect_harness: None) -> None:
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import ArtifactFilter, ArtifactFilterKey

    from flows.pipeline import capreq_pipeline

    config = tiny_config(tmp_path, experiment="ui_check")
    capreq_pipeline(config)
    with get_client(sync_client=True) as client:
        found = client.read_artifacts(
            artifact_filter=ArtifactFilter(
                key=ArtifactFilterKey(any_=["ui-check-label-table", "ui-check-model"])
            )
        )
    by_key = {a.key: a for a in found}
    assert set(by_key) == {"ui-check-label-table", "ui-check-model"}
    model_text = str(by_key["ui-check-model"].data)
    assert "A: capability per agent type" in model_text and "| P |" in model_text
    assert "explore" in str(by_key["ui-check-label-table"].data)


def test_every_stage_has_its_task_in_one_table() -> None:
    from capreq.errors import ConfigError
    from capreq.pipeline import STAGES
    from tasks import STAGE_TASKS, stage_task

    assert list(STAGE_TASKS) == list(STAGES)
    assert all(task.name == stage for stage, task in STAGE_TASKS.items())
    with pytest.raises(ConfigError, match="unknown stage 'lern'; stages: sample, "):
        stage_task("lern")


def test_stage_flow_names_the_stage_to_run_first(tmp_path: Path, prefect_harness: None) -> None:
    from flows.stages import learn_flow, sample_flow

    config = tiny_config(tmp_path)
    with pytest.raises(DataError, match="--from simulate"):
        learn_flow(config)
    assert sample_flow(config)["status"] == "ran"
    assert sample_flow(config)["status"] == "cached"
    assert sample_flow(config, force=True)["status"] == "ran"


def test_evaluation_flow_writes_table_and_caches_cases(tmp_path: Path, prefect_harness: None) -> None:
    from flows.evaluation import capreq_evaluation
    from tasks.evaluation import EvaluationConfig

    config = EvaluationConfig(data_dir=tmp_path, cases=[0], seeds=[0], modes=["random"], per_task=20)
    report = capreq_evaluation(config)
    table = pd.read_parquet(report["paths"]["evaluation"])
    assert list(table["case"].unique()) == [0] and set(table["mode"]) == {"random"}
    assert Path(report["paths"]["figure"]).stat().st_size > 0
    case_file = tmp_path / "evaluation" / "cases" / "case_0.parquet"
    stamp = case_file.stat().st_mtime_ns
    capreq_evaluation(config)
    assert case_file.stat().st_mtime_ns == stamp  # cached: not recomputed


SWEEP_SCRIPT = """
import sys
from capreq.config import ExperimentConfig
from tasks.simulate import simulate
config = ExperimentConfig.model_validate_json(sys.argv[1])
simulate.fn(config, str(config.experiment_dir()), {})
"""


def test_simulate_killed_mid_sweep_keeps_finished_trials(tmp_path: Path) -> None:
    from tasks.common import add_progress_hook, remove_progress_hook
    from tasks.sample import sample
    from tasks.simulate import simulate

    config = apply_overrides(tiny_config(tmp_path / "killed"), {"sim.trials": 20, "sim.region_m": 6.0})
    exp = config.experiment_dir()
    sample.fn(config, str(exp), {})
    proc = subprocess.Popen(
        [sys.executable, "-c", SWEEP_SCRIPT, config.model_dump_json()],
        env={**os.environ},
        start_new_session=True,
    )
    rows = exp / "trials.d"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(rows.rglob("*.json"))) < 12:
        assert proc.poll() is None, "the sweep finished before it could be killed"
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = len(list(rows.rglob("*.json")))
    assert kept >= 12 and not artifact_path(exp, "trials").exists()

    seen: list[tuple[int, int]] = []

    def hook(stage: str, done: int, total: int) -> None:
        seen.append((done, total))

    add_progress_hook(hook)
    try:
        simulate.fn(config, str(exp), {})
    finally:
        remove_progress_hook(hook)
    assert seen[0][0] == kept and seen[0][1] > kept  # resumed: only the missing trials ran
    resumed = pd.read_parquet(artifact_path(exp, "trials"))

    fresh = apply_overrides(config, {"data_dir": str(tmp_path / "fresh")})
    sample.fn(fresh, str(fresh.experiment_dir()), {})
    simulate.fn(fresh, str(fresh.experiment_dir()), {})
    pd.testing.assert_frame_equal(resumed, pd.read_parquet(artifact_path(fresh.experiment_dir(), "trials")))


def test_evaluation_config_names_unknown_choices_before_any_run() -> None:

    from tasks.evaluation import EvaluationConfig

    with pytest.raises(ValidationError, match=r"cases: unknown \[9\]"):
        EvaluationConfig(cases=[9])
    with pytest.raises(ValidationError, match="methods: unknown"):
        EvaluationConfig(methods=["magic"])
    assert EvaluationConfig(cases=[3], seeds=[4]).options()["seeds"] == [4]
