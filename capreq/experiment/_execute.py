"""Run an allocation plan back through the simulator: tasks start when their team is there, agents move on."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence

import numpy as np
import pandas as pd

from capreq.allocate import AllocationProblem, AllocationResult, next_legs, precedence_order
from capreq.config import ExperimentConfig, TaskConfig
from capreq.errors import DataError
from capreq.sim import simulate_trial, trial_seed
from capreq.space import team_id

# (agent_types, task, team_counts, seed, sim, trial) -> TrialRecord with .completion_s / .completed
Simulate = Callable[..., object]
COLUMNS = [
    "task",
    "team_id",
    "planned_start_s",
    "start_s",
    "finish_s",
    "duration_s",
    "threshold_s",
    "met",
    "completed",
]


def execute_plan(
    config: ExperimentConfig,
    problem: AllocationProblem,
    result: AllocationResult,
    seed: int,
    simulate: Simulate | None = None,
) -> tuple[pd.DataFrame, float]:
    """Simulate every task of the plan with its team, in route order; (execution table, mission_s).

    A task starts when the last agent of its team arrives (travel along the planned legs at the
    planned travel times), lasts what the simulator says, and its agents leave when it ends. A trial
    that does not complete lasts sim.time_cap_s and counts as a missed threshold.
    """
    if not result.has_plan:
        raise DataError(f"cannot execute a result with status {result.status!r}")
    simulate = simulate_trial if simulate is None else simulate

    n_tasks, s, u = problem.n_tasks, problem.start, problem.terminal
    order = _route_order(problem, result.routes)
    arrivals: list[list[float]] = [[] for _ in range(n_tasks)]
    for k, path in result.routes:
        if path[1] != u:
            arrivals[path[1]].append(float(problem.travel_time[k, s, path[1]]))
    leaving = next_legs(problem, result.routes)
    rows, mission = [], 0.0
    for task in order:
        counts = [int(c) for c in result.teams[:, task]]
        cfg = _task_config(config, problem.task_name(task))
        start = max(arrivals[task])
        record = simulate(
            config.agent_types, cfg, counts, trial_seed(seed, cfg.name, team_id(counts), 0), config.sim, 0
        )
        done = bool(getattr(record, "completed", False)) and np.isfinite(record.completion_s)
        duration = float(record.completion_s) if done else float(config.sim.time_cap_s)
        finish = start + duration
        for k, nxt in leaving[task]:
            arrive = finish + float(problem.travel_time[k, task, nxt])
            if nxt == u:
                mission = max(mission, arrive)
            else:
                arrivals[nxt].append(arrive)
        rows.append(
            {
                "task": cfg.name,
                "team_id": team_id(counts),
                "planned_start_s": float(result.start_times[task]),
                "start_s": start,
                "finish_s": finish,
                "duration_s": duration,
                "threshold_s": float(cfg.threshold_s),
                "met": bool(done and duration <= cfg.threshold_s),
                "completed": done,
            }
        )
    return pd.DataFrame(rows, columns=COLUMNS), float(mission)


def _task_config(config: ExperimentConfig, name: str) -> TaskConfig:
    """The config's task of this name (the problem must come from the same config)."""
    try:
        return config.task(name)
    except Exception as exc:
        raise DataError(f"plan task {name!r} is not a task of config {config.experiment!r}") from exc


def _route_order(problem: AllocationProblem, routes: Sequence[tuple[int, list[int]]]) -> list[int]:
    """Served tasks in an order where every agent's earlier task comes first."""
    preds: dict[int, set[int]] = {}
    for _, path in routes:
        inner = [n for n in path if n < problem.n_tasks]
        for n in inner:
            preds.setdefault(n, set())
        for a, b in itertools.pairwise(inner):
            preds[b].add(a)
    try:
        return precedence_order(preds)
    except ValueError as exc:
        raise DataError(f"plan {exc}") from exc
