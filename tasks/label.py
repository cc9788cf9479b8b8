"""The label stage as a Prefect task: labels.parquet from trials.parquet."""

from __future__ import annotations

from typing import Any

from prefect import task

from capreq.config import ExperimentConfig
from capreq.io import read_parquet, write_parquet
from capreq.pipeline import artifact_path, stage_outputs
from capreq.trials import label_trials
from tasks.common import log, stage_policy


@task(name="label", cache_policy=stage_policy("label"), persist_result=True)
def label(config: ExperimentConfig, exp_dir: str, inputs: dict[str, Any]) -> dict[str, Any]:
    """Turn trial outcomes into validity labels per (task, team) and write labels.parquet."""
    trials = read_parquet(artifact_path(exp_dir, "trials"))
    labels = label_trials(trials, config)
    write_parquet(labels, artifact_path(exp_dir, "labels"))
    log(f"labelled {len(labels)} teams: {int(labels['valid'].sum())} valid")
    return stage_outputs(exp_dir, "label")
