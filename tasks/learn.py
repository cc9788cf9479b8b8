"""The learn stage as a Prefect task: A and b (tables and model.json), the report and the label table
(with the teams told by their own trials and those their labels imply, per task)."""

from __future__ import annotations

from typing import Any

from prefect import task

from capreq.config import ExperimentConfig
from capreq.io import read_parquet, write_bytes_atomic, write_json, write_parquet
from capreq.learn import bootstrap_from_labels, implied_counts, learn_from_labels
from capreq.pipeline import artifact_path, stage_outputs
from capreq.trials import label_table, task_space
from tasks.common import log, stage_policy


@task(name="learn", cache_policy=stage_policy("learn"), persist_result=True)
def learn(config: ExperimentConfig, exp_dir: str, inputs: dict[str, Any]) -> dict[str, Any]:
    """Fit the capability model to the labels; write its tables, model.json, report and label table."""
    labels = read_parquet(artifact_path(exp_dir, "labels"))
    trials = read_parquet(artifact_path(exp_dir, "trials"))
    model, report = learn_from_labels(labels, config)
    write_parquet(model.capability_table(), artifact_path(exp_dir, "capabilities"))
    write_parquet(model.requirement_table(), artifact_path(exp_dir, "requirements"))
    write_bytes_atomic(artifact_path(exp_dir, "model"), model.to_json().encode())
    write_json(report, artifact_path(exp_dir, "learn_report"))
    table = label_table(trials, labels, config, model)
    implied = implied_counts(config, [task_space(config, t) for t in config.tasks], labels)
    write_parquet(table.merge(implied, on="task", how="left"), artifact_path(exp_dir, "label_table"))
    # learning.bootstrap refits on the runner's worker count (n_boot 0 and empty tables when unset)
    boot = bootstrap_from_labels(labels, config, workers=config.runner.workers)
    write_json(boot, artifact_path(exp_dir, "bootstrap"))
    log(f"learned A {model.A.shape} and b {model.b.shape}")
    return stage_outputs(exp_dir, "learn")
