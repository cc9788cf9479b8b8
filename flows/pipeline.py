"""The case-study pipeline flow: sample -> simulate -> label -> learn -> allocate -> execute -> visualize."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from prefect import flow

from capreq.config import ExperimentConfig, absolute_data_dir, apply_overrides
from capreq.pipeline import (
    RUNS_DIRNAME,
    RunSummary,
    StageRecord,
    experiment_lock,
    headline,
    interrupted,
    plan_run,
    utc_stamp,
)
from flows.common import run_stage, write_summary
from flows.logs import run_log, run_logger
from flows.publish import publish_stage


def pipeline_run_name() -> str:
    """Flow-run name for the UI: 'paper_case_study', '... --from learn' or '... --only label'."""
    from prefect.runtime import flow_run

    params = flow_run.parameters
    config = params.get("config")
    name = getattr(config, "experiment", None) or (config or {}).get("experiment", "capreq")
    words = [str(name)]
    for flag, key in (("--from", "from_stage"), ("--only", "only")):
        if params.get(key):
            words.append(f"{flag} {params[key]}")
    words += [f"--set {key}={value}" for key, value in (params.get("overrides") or {}).items()]
    return " ".join(words)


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
    return run_pipeline(config, from_stage=from_stage, only=only, overrides=overrides)


def run_pipeline(
    config: ExperimentConfig,
    from_stage: str | None = None,
    only: str | None = None,
    overrides: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """The pipeline's body (inside a flow run): run the planned stages under the experiment's lock,
    log to runs/<stamp>.log, write run_summary.json and keep it as runs/<stamp>.json."""
    exp_dir = config.experiment_dir()
    stamp = utc_stamp()
    summary = RunSummary()
    extra: dict[str, Any] = {}
    with experiment_lock(exp_dir), run_log(exp_dir / RUNS_DIRNAME / f"{stamp}.log") as log_path:
        try:
            _run_stages(config, exp_dir, summary, from_stage, only, extra)
        finally:
            done = {r.stage for r in summary.records if r.status in ("ran", "cached")}
            write_summary(
                exp_dir,
                summary.rows(),
                summary.total_seconds(),
                experiment=config.experiment,
                from_stage=from_stage,
                only=only,
                overrides=overrides or {},
                stamp=stamp,
                started_utc=stamp,
                log=str(log_path),
                headline=headline(exp_dir, done),
                **extra,
            )
    return summary.rows()


def _run_stages(
    config: ExperimentConfig,
    exp_dir: Path,
    summary: RunSummary,
    from_stage: str | None,
    only: str | None,
    extra: dict[str, Any],
) -> None:
    """Run the planned stages into `summary`; a failure or Ctrl-C is recorded against its stage."""
    stage = ""
    try:
        for plan in plan_run(config, from_stage, only):
            stage = plan.stage
            if plan.action == "skip":
                summary.add(StageRecord(stage, "skipped", note=plan.reason))
                continue
            record, result = run_stage(config, exp_dir, plan)
            summary.add(record)
            if record.status == "ran" and result.get("runner"):
                extra["runner"] = result["runner"]
            publish_stage(config.experiment, exp_dir, stage)
    except BaseException as exc:
        if isinstance(exc, KeyboardInterrupt) or interrupted():
            summary.add(StageRecord(stage, "interrupted", note="stopped by Ctrl-C"))
            run_logger().warning(f"{stage}: stopped by Ctrl-C; finished trials and stages are kept")
        else:
            summary.add(StageRecord(stage, "failed", note=f"{type(exc).__name__}: {exc}"[:300]))
            run_logger().error(f"{stage} failed: {type(exc).__name__}: {exc}", exc_info=exc)
        raise
