"""The case-study pipeline flow: sample -> simulate -> label -> learn -> allocate -> execute -> visualize."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from prefect import flow

from capreq.config import ExperimentConfig, absolute_data_dir, apply_overrides
from capreq.pipeline import RunSummary, StageRecord, plan_run
from flows.common import run_stage, write_summary
from flows.publish import publish_stage


def pipeline_run_name() -> str:
    """Flow-run name for the UI: 'paper_case_study', '... --from learn' or '... --only label'."""
    from prefect.runtime import flow_run

    params = flow_run.parameters
    config = params.get("config")
    name = getattr(config, "experiment", None) or (config or {}).get("experiment", "capreq")
    for flag, key in (("--from", "from_stage"), ("--only", "only")):
        if params.get(key):
            return f"{name} {flag} {params[key]}"
    return str(name)


@flow(name="capreq-pipeline", flow_run_name=pipeline_run_name)
def capreq_pipeline(
    config: ExperimentConfig,
    from_stage: str | None = None,
    only: str | None = None,
    overrides: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """Run every stage of an experiment, each from its cache when nothing it depends on changed.

    from_stage: rerun that stage and every later one; only: rerun that one stage and stop after it
    (earlier stages come from their cache). overrides: dotted config keys, e.g.
    {"learning.alpha_a": 0.5}. Artifacts land under config.data_dir / config.experiment.
    """
    config = absolute_data_dir(apply_overrides(config, overrides), Path.cwd())
    return run_pipeline(config, from_stage=from_stage, only=only)


def run_pipeline(
    config: ExperimentConfig, from_stage: str | None = None, only: str | None = None
) -> list[dict[str, Any]]:
    """The pipeline's body (inside a flow run): run the planned stages, write run_summary.json."""
    exp_dir = config.experiment_dir()
    summary = RunSummary()
    stage = ""
    try:
        for plan in plan_run(config, from_stage, only):
            stage = plan.stage
            if plan.action == "skip":
                summary.add(StageRecord(stage, "skipped", note=plan.reason))
                continue
            record, _ = run_stage(config, exp_dir, plan)
            summary.add(record)
            publish_stage(config.experiment, exp_dir, stage)
    except Exception as exc:
        summary.add(StageRecord(stage, "failed", note=f"{type(exc).__name__}: {exc}"[:300]))
        raise
    finally:
        write_summary(
            exp_dir,
            summary.rows(),
            summary.total_seconds(),
            experiment=config.experiment,
            from_stage=from_stage,
            only=only,
        )
    return summary.rows()
