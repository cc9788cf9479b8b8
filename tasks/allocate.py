"""The allocate stage as a Prefect task: plan.parquet, routes.parquet, allocation_report.json."""

from __future__ import annotations

from typing import Any

from prefect import task

from capreq.allocate import (
    check_plan,
    plan_tables,
)
from capreq.config import ExperimentConfig
from capreq.experiment import experiment_inputs, plan_with_policy
from capreq.io import write_json, write_parquet
from capreq.pipeline import artifact_path, require_fresh, stage_outputs
from tasks.common import log, stage_policy


@task(name="allocate", cache_policy=stage_policy("allocate"), persist_result=True)
def allocate(config: ExperimentConfig, exp_dir: str, inputs: dict[str, Any]) -> dict[str, Any]:
    """Plan teams, routes and a schedule with the learned model; write the plan, routes and report."""
    # `--only allocate` after new trials or labels: plan with no model older than what it came from
    require_fresh(exp_dir, ["model"])
    # allocation.teams: the team policy, with the labels and bootstrap refits it needs
    model, labels, bootstrap = experiment_inputs(config, exp_dir)
    problem, result, _ = plan_with_policy(config, model, labels=labels, bootstrap=bootstrap)
    plan, routes = plan_tables(result, problem, config)
    violations = check_plan(problem, result) if result.has_plan else []
    write_parquet(plan, artifact_path(exp_dir, "plan"))
    write_parquet(routes, artifact_path(exp_dir, "routes"))
    write_json({**result.to_dict(), "violations": violations}, artifact_path(exp_dir, "allocation_report"))
    log(
        f"allocation {result.status}: objective {result.objective:.2f}, makespan {result.makespan:.1f} s, "
        f"{len(result.routes)} agents, plan check {violations or 'ok'}"
    )
    return stage_outputs(exp_dir, "allocate")
