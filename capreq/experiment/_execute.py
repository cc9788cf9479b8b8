"""Run an allocation plan back through the simulator: tasks start when their team is there, agents move on."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np
import pandas as pd

from capreq.allocate import AllocationProblem, AllocationResult, next_legs, precedence_order
from capreq.config import ExperimentConfig, TaskConfig
from capreq.errors import DataError
from capreq.sim import simulate_trial, trial_seed
from capreq.space import team_id


class TrialOutcome(Protocol):
    """What `execute_plan` reads of a simulated trial: a TrialRecord, or anything with these."""

    @property
    def completion_s(self) -> float:
        """Seconds until the task was done (NaN when not completed)."""
        ...


# (agent_types, task, team_counts, seed, sim, trial) -> TrialRecord (or another TrialOutcome; an
# outcome without `completed` counts as not completed)
Simulate = Callable[..., TrialOutcome]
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

    Parameters
    ----------
    config : ExperimentConfig
        The agent types, tasks (thresholds) and sim settings.
    problem : AllocationProblem
        The problem the plan solves (its tasks must be tasks of `config`).
    result : AllocationResult
        The plan: teams, routes and planned start times.
    seed : int
        Base seed of the trials (one trial per task, seeded by `capreq.sim.trial_seed`).
    simulate : callable, optional
        ``simulate(agent_types, task, team_counts, seed, sim, trial)`` returning a record with
        ``completion_s`` (and ``completed``); default `capreq.sim.simulate_trial`.

    Returns
    -------
    table : DataFrame
        One row per served task in execution order: task, team_id, planned_start_s, start_s,
        finish_s, duration_s, threshold_s, met, completed.
    mission_s : float
        When the last agent reaches the terminal depot.

    Raises
    ------
    DataError
        When the result carries no plan, a planned task is not a task of `config`, or the routes
        visit tasks in a cycle.

    Examples
    --------
    One lifter serves "look" (10 m from the depot) and then "fetch" (20 m); a stand-in simulator
    says look takes 2.5 s and fetch 18.5 s (over its 15 s threshold):

    >>> from types import SimpleNamespace
    >>> import numpy as np
    >>> from capreq.allocate import AllocationProblem, AllocationResult
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> nodes = np.array([10.0, 20.0, 0.0, 0.0])  # look, fetch, start depot, terminal depot (metres)
    >>> metres = np.abs(nodes[:, None] - nodes[None])
    >>> travel = np.stack([metres / 1.0, metres / 0.5])  # (K, M + 2, M + 2) seconds: scout, lifter
    >>> problem = AllocationProblem(
    ...     np.eye(2), np.eye(2), np.array([0, 1]), travel, np.array([[3.5, 15.0]] * 2), travel,
    ...     np.array([1e3, 1e3]), task_names=("look", "fetch"), agent_types=("scout", "lifter"),
    ... )
    >>> result = AllocationResult(
    ...     status="optimal", objective=0.0, bound=0.0, gap=0.0, solve_seconds=0.0,
    ...     teams=np.array([[0, 0], [1, 1]]), routes=[(1, [2, 0, 1, 3])], start_times=np.array([20.0, 43.5]),
    ...     makespan=98.5,
    ... )
    >>> def simulate(agent_types, task, team_counts, seed, sim, trial):
    ...     return SimpleNamespace(completed=True, completion_s={"look": 2.5, "fetch": 18.5}[task.name])
    >>> table, mission_s = execute_plan(config, problem, result, seed=0, simulate=simulate)
    >>> table[["task", "team_id", "start_s", "finish_s", "met"]].to_dict("list")
    ... # doctest: +NORMALIZE_WHITESPACE
    {'task': ['look', 'fetch'], 'team_id': ['0-1', '0-1'], 'start_s': [20.0, 42.5], 'finish_s': [22.5, 61.0],
     'met': [True, False]}
    >>> mission_s  # 40 s back from fetch
    101.0
    """
    if not result.has_plan:
        raise DataError(f"cannot execute a result with status {result.status.value!r}")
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
