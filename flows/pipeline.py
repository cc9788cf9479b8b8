"""The case-study pipeline flow: sample -> simulate -> label -> learn -> allocate -> execute -> visualize.

One flow, `capreq-pipeline`, with two ways in and one body (`run_plan`):

- `capreq_pipeline(config, from_stage, only, overrides)` starts from parameters (a deployment's flow
  run, a call from Python): it resolves the run (`capreq.pipeline.resolve_run`) and takes the
  experiment's lock itself.
- `planned_pipeline(summary)` is what `capreq run` calls with the `RunPlan` it resolved, and the lock
  it took, before Prefect started: the flow runs that plan as it is.
"""

from __future__ import annotations

from typing import Any

from prefect import Flow, flow
from prefect.exceptions import TerminationSignal
from pydantic_core import to_jsonable_python

from capreq.artifacts import RUNS_DIR
from capreq.config import ExperimentConfig
from capreq.pipeline import (
    RunPlan,
    RunSummary,
    StageRecord,
    experiment_lock,
    interrupted,
    resolve_run,
    run_name,
)
from flows.common import run_stage
from flows.logs import run_log, run_logger
from flows.publish import publish_stage
from tasks.cache_keys import CacheCheck, check_cache

FLOW_NAME = "capreq-pipeline"


def pipeline_run_name() -> str:
    """Flow-run name for the UI: 'paper_case_study', '... --from learn' or '... --only label --set ...'."""
    from prefect.runtime import flow_run

    params = flow_run.parameters
    if params.get("plan") is not None:  # planned_pipeline's flow
        plan = params["plan"]
        return (plan if isinstance(plan, RunPlan) else RunPlan.model_validate(plan)).run_name()
    config = params.get("config")
    name = getattr(config, "experiment", None) or (config or {}).get("experiment", "capreq")
    return run_name(str(name), params.get("from_stage"), params.get("only"), params.get("overrides"))


class _PlannedFlow(Flow[[RunPlan], Any]):
    """A flow called with a `RunPlan`: its parameter made JSON for the API by pydantic.

    Prefect's own `serialize_parameters` imports FastAPI for its encoder, which costs a rerun a good
    part of a second; for a pydantic model both give the same JSON.
    """

    def serialize_parameters(self, parameters: dict[str, Any]) -> dict[str, Any]:
        """The parameters as JSON-ready values (a placeholder for one pydantic cannot encode)."""
        serialized: dict[str, Any] = {}
        for key, value in parameters.items():
            try:
                serialized[key] = to_jsonable_python(value)
            except Exception:  # as Prefect does: the run goes on, the API shows the type
                serialized[key] = f"<{type(value).__name__}>"
        return serialized


@flow(name=FLOW_NAME, flow_run_name=pipeline_run_name)
def capreq_pipeline(
    config: ExperimentConfig,
    from_stage: str | None = None,
    only: str | None = None,
    overrides: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """Run every stage of an experiment, each from its cache when nothing it depends on changed.

    from_stage: rerun that stage and every later one; only: rerun that one stage and stop after it
    (earlier stages come from their cache). overrides: dotted config keys, e.g.
    {"learning.alpha_a": 0.5}. Artifacts land under config.data_dir / config.experiment (a relative
    data_dir resolves against the working directory). Returns the summary's rows.
    """
    plan = resolve_run(config, from_stage, only, overrides)
    summary = plan.new_summary()
    with experiment_lock(plan.experiment_dir):  # this process has not taken it (unlike `capreq run`)
        run_plan(plan, summary)
    return summary.rows()


def planned_pipeline(
    summary: RunSummary, checks: dict[str, CacheCheck] | None = None
) -> Flow[[RunPlan], RunSummary]:
    """The pipeline flow of a run resolved before Prefect started (`capreq run`); it fills `summary`.

    Call the result with the `RunPlan`, holding the experiment's lock. The caller makes `summary`
    (`RunPlan.new_summary`) and keeps it, so it has the run's summary in-process however the flow
    ends: when a stage fails or Ctrl-C stops the run, the exception leaves the flow unchanged (Prefect
    marks the flow run Failed or Crashed, as for any flow) and `summary` holds every stage up to the
    one that stopped. That is also why the summary is not a parameter: Prefect would validate a copy
    and send it to the API. `checks` is what `tasks.cache_keys.check_cache` found under the lock.
    """

    def capreq_pipeline_planned(plan: RunPlan) -> RunSummary:
        """Run the stages of a resolved run (see planned_pipeline)."""
        return run_plan(plan, summary, checks)

    return _PlannedFlow(capreq_pipeline_planned, name=FLOW_NAME, flow_run_name=pipeline_run_name)


def recorded_pipeline(checks: dict[str, CacheCheck]) -> Flow[[RunPlan], None]:
    """The pipeline flow of a run `capreq run` answered from the cache alone (flows.cached), to record it.

    Each planned stage is its Cached task run (read from the record the check found), with the same
    log lines and UI artifacts as any run; nothing runs or is written in the experiment folder.
    """

    def capreq_pipeline_cached(plan: RunPlan) -> None:
        """Record the Cached stages of a run answered from the cache (see recorded_pipeline)."""
        run_logger().info("every stage came from its cache: `capreq run` answered without Prefect")
        for stage_plan in plan.stages:
            if stage_plan.action == "skip":
                continue
            run_stage(
                plan.config, plan.experiment_dir, stage_plan, checks[stage_plan.stage], record_only=True
            )
            publish_stage(plan.config.experiment, plan.experiment_dir, stage_plan.stage)

    return _PlannedFlow(capreq_pipeline_cached, name=FLOW_NAME, flow_run_name=pipeline_run_name)


def run_plan(plan: RunPlan, summary: RunSummary, checks: dict[str, CacheCheck] | None = None) -> RunSummary:
    """The pipeline's body (inside a flow run, under the experiment's lock): run the planned stages into
    `summary`, log to runs/<stamp>.log, write run_summary.json and keep it as runs/<stamp>.json.

    `checks` (`tasks.cache_keys.check_cache`, computed here when not given) names the stages that
    come from their cache before anything runs."""
    exp_dir = plan.experiment_dir
    if checks is None:
        checks = check_cache(plan.config, exp_dir, list(plan.stages))
    summary.begin()
    with run_log(exp_dir / RUNS_DIR / f"{summary.stamp}.log") as log_path:
        summary.log = str(log_path)
        try:
            _run_stages(plan, summary, checks)
        finally:
            summary.finish(exp_dir)
            summary.write(exp_dir)
    return summary


def _run_stages(plan: RunPlan, summary: RunSummary, checks: dict[str, CacheCheck]) -> None:
    """Run the planned stages into `summary`; a failure or Ctrl-C is recorded against its stage."""
    exp_dir = plan.experiment_dir
    stage = ""
    try:
        for stage_plan in plan.stages:
            stage = stage_plan.stage
            if stage_plan.action == "skip":
                summary.add(StageRecord(stage, "skipped", note=stage_plan.reason))
                continue
            record, result = run_stage(plan.config, exp_dir, stage_plan, checks.get(stage))
            if record.status == "ran":  # what follows reads what this stage just wrote
                checks = {}
            summary.add(record)
            if record.status == "ran" and result.get("runner"):
                summary.runner = result["runner"]
            publish_stage(plan.config.experiment, exp_dir, stage)
    except BaseException as exc:
        # SIGTERM inside a flow run is Prefect's TerminationSignal (its engine installs that handler)
        if isinstance(exc, (KeyboardInterrupt, TerminationSignal)) or interrupted():
            summary.add(StageRecord(stage, "interrupted", note="stopped by Ctrl-C"))
            run_logger().warning(f"{stage}: stopped by Ctrl-C; finished trials and stages are kept")
        else:
            summary.add(StageRecord(stage, "failed", note=f"{type(exc).__name__}: {exc}"[:300]))
            run_logger().error(f"{stage} failed: {type(exc).__name__}: {exc}", exc_info=exc)
        raise
