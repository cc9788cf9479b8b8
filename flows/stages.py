"""One flow per stage, for users who run just that stage (its inputs must already be on disk)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from prefect import Flow, flow

from capreq.config import ExperimentConfig, absolute_data_dir
from capreq.pipeline import StagePlan, experiment_lock
from flows.common import check_inputs, run_stage
from flows.publish import publish_stage


def run_single_stage(config: ExperimentConfig, stage: str, force: bool = False) -> dict[str, Any]:
    """Run one stage from the artifacts on disk (cached unless forced); returns its summary row."""
    config = absolute_data_dir(config, Path.cwd())
    exp_dir = config.experiment_dir()
    check_inputs(config, exp_dir, stage)
    plan = StagePlan(stage, "force" if force else "cache", "forced" if force else "")
    with experiment_lock(exp_dir):  # not while a pipeline run writes the same folder
        record, _ = run_stage(config, exp_dir, plan)
    publish_stage(config.experiment, exp_dir, stage)
    return vars(record)


@flow(name="capreq-sample")
def sample_flow(config: ExperimentConfig, force: bool = False) -> dict[str, Any]:
    """Sample the teams to try (teams.parquet)."""
    return run_single_stage(config, "sample", force)


@flow(name="capreq-simulate")
def simulate_flow(config: ExperimentConfig, force: bool = False) -> dict[str, Any]:
    """Run the trials of the sampled teams (trials.parquet, traces/, trials.d/)."""
    return run_single_stage(config, "simulate", force)


@flow(name="capreq-label")
def label_flow(config: ExperimentConfig, force: bool = False) -> dict[str, Any]:
    """Label each team valid or not from its trials (labels.parquet)."""
    return run_single_stage(config, "label", force)


@flow(name="capreq-learn")
def learn_flow(config: ExperimentConfig, force: bool = False) -> dict[str, Any]:
    """Learn A and b from the labels (capabilities/requirements.parquet, model.json, reports)."""
    return run_single_stage(config, "learn", force)


@flow(name="capreq-allocate")
def allocate_flow(config: ExperimentConfig, force: bool = False) -> dict[str, Any]:
    """Plan teams, routes and a schedule with the learned model (plan/routes.parquet)."""
    return run_single_stage(config, "allocate", force)


@flow(name="capreq-execute")
def execute_flow(config: ExperimentConfig, force: bool = False) -> dict[str, Any]:
    """Run the plan back through the simulator (execution.parquet)."""
    return run_single_stage(config, "execute", force)


@flow(name="capreq-visualize")
def visualize_flow(config: ExperimentConfig, force: bool = False) -> dict[str, Any]:
    """Save rerun recordings of the trials, the model and the plan (recordings/*.rrd)."""
    return run_single_stage(config, "visualize", force)


STAGE_FLOWS: dict[str, Flow] = {
    "sample": sample_flow,
    "simulate": simulate_flow,
    "label": label_flow,
    "learn": learn_flow,
    "allocate": allocate_flow,
    "execute": execute_flow,
    "visualize": visualize_flow,
}
