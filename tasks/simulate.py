"""The simulate stage as a Prefect task: trials.parquet (+ traces/, trials.d/) from teams.parquet.

With the threads runner the sweep runs in one task on its own process pool. With processes or Dask,
the team rows are split into coarse batches and a nested flow runs one Prefect task per batch on that
runner; every finished trial lands in trials.d/ at once, so the gathering sweep afterwards (and any
rerun after a kill -9) only reads them back.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd
from prefect import flow, task
from prefect.futures import as_completed

from capreq.config import ExperimentConfig
from capreq.io import read_parquet, write_parquet
from capreq.pipeline import artifact_path, stage_outputs, team_batches
from capreq.sim import run_sweep
from capreq.trials import kept_imported_trials, record_trials_source
from tasks.common import log, report_progress, stage_policy
from tasks.runners import batch_count, make_task_runner, runner_label


@task(name="simulate-batch", retries=1)
def simulate_batch(config: ExperimentConfig, exp_dir: str, teams: list[dict[str, Any]]) -> int:
    """Run every trial of a batch of (task, team) rows into trials.d/; returns the trial count."""
    run_sweep(config, pd.DataFrame(teams), Path(exp_dir), workers=1)
    return len(teams) * config.sim.trials


@flow(name="capreq-simulate-batches")
def simulate_batches(config: ExperimentConfig, exp_dir: str, batches: list[list[dict[str, Any]]]) -> str:
    """Fan the batches out on this flow's task runner; report trials done as batches finish.

    Returns what ran them (for the run summary): the runner and, on Dask, the scheduler's address.
    """
    total = sum(len(b) for b in batches) * config.sim.trials
    futures = [simulate_batch.submit(config, exp_dir, batch) for batch in batches]
    done = 0
    report_progress("simulate", 0, total)
    for future in as_completed(futures):
        done += future.result()
        report_progress("simulate", done, total)
    return runner_label(config.runner, _scheduler_address())


def _scheduler_address() -> str | None:
    """The Dask scheduler this flow's task runner is connected to (None for other runners)."""
    from prefect.context import FlowRunContext

    context = FlowRunContext.get()
    client = getattr(context.task_runner, "client", None) if context else None
    return getattr(getattr(client, "scheduler", None), "address", None)


@task(name="simulate", cache_policy=stage_policy("simulate"), persist_result=True)
def simulate(config: ExperimentConfig, exp_dir: str, inputs: dict[str, Any]) -> dict[str, Any]:
    """Run config.sim.trials trials of every sampled team (resuming from trials.d/); write trials.parquet."""
    imported = kept_imported_trials(config, exp_dir)  # imported trials are never simulated over
    if imported is not None:
        log(f"kept {len(imported)} imported trials (trials_source.json): nothing simulated")
        return stage_outputs(exp_dir, "simulate")
    teams = read_parquet(artifact_path(exp_dir, "teams"), columns=["task", "team_id"])
    ran_on = f"threads (sim.workers {config.sim.workers} processes)"
    if config.runner.kind != "threads":
        batches = [b.to_dict(orient="records") for b in team_batches(teams, batch_count(config.runner))]
        log(f"fanning {len(teams)} teams out in {len(batches)} batches on {config.runner.kind}")
        runner = make_task_runner(config.runner)
        ran_on = simulate_batches.with_options(task_runner=runner)(config, exp_dir, batches)
        log(f"batches ran on {ran_on}")
    trials = run_sweep(
        config,
        teams,
        Path(exp_dir),
        workers=config.sim.workers,
        progress=lambda done, total: report_progress("simulate", done, total),
    )
    write_parquet(trials, artifact_path(exp_dir, "trials"))
    record_trials_source(exp_dir, "simulated", config=config)
    log(f"{len(trials)} trials, {int(trials['completed'].sum())} completed")
    return {**stage_outputs(exp_dir, "simulate"), "runner": ran_on}
