"""The execute stage as a Prefect task: run the plan back through the simulator (execution.parquet)."""

from __future__ import annotations

from typing import Any

from prefect import task

from capreq.allocate import load_plan
from capreq.config import ExperimentConfig
from capreq.experiment import execute_plan, execute_seeds, execution_seeds, rate_table
from capreq.io import write_json, write_parquet
from capreq.pipeline import artifact_path, stage_outputs
from tasks.common import log, stage_policy


@task(name="execute", cache_policy=stage_policy("execute"), persist_result=True)
def execute(config: ExperimentConfig, exp_dir: str, inputs: dict[str, Any]) -> dict[str, Any]:
    """Simulate every planned task with its team in route order; write the execution table and report."""
    _, problem, result = load_plan(config, exp_dir)
    table, mission_s = execute_plan(config, problem, result, seed=config.seed)
    write_parquet(table, artifact_path(exp_dir, "execution"))
    n_met = int(table["met"].sum())
    # execution.seeds > 1: the plan again under seeds seed+1 ... seed+N, each task's success rate
    seeds = config.execution.seeds
    runs = table.assign(seed=config.seed)
    if seeds > 1:
        runs, _ = execute_seeds(
            config, problem, result, execution_seeds(config, seeds), workers=config.sim.workers
        )
    rates = rate_table(runs)
    write_json(
        {
            "mission_s": mission_s,
            "planned_makespan_s": result.makespan,
            "n_tasks": len(table),
            "n_met": n_met,
            "all_met": n_met == len(table),
            "seeds": seeds,
            "runs_all_met": int(rates["met"].iloc[-1]),
            "rates": rates.to_dict("records"),
        },
        artifact_path(exp_dir, "execution_report"),
    )
    log(
        f"executed: mission {mission_s:.1f} s (planned {result.makespan:.1f} s), "
        f"{n_met}/{len(table)} thresholds met"
    )
    return stage_outputs(exp_dir, "execute")
