"""Run an allocation plan back through the simulator: tasks start when their team is there, agents move on.

`execute_seeds` repeats the execution under many seeds and `rate_table` turns the runs into each
task's success rate with an interval (docs/uncertainty.md).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from statistics import NormalDist
from typing import Any, Protocol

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


def execution_seeds(config: ExperimentConfig, n_seeds: int) -> list[int]:
    """The seeds of `n_seeds` executions: seed + 1 ... seed + n (the trials themselves used seed)."""
    return [int(config.seed) + 1 + j for j in range(int(n_seeds))]


def execute_seeds(
    config: ExperimentConfig,
    problem: AllocationProblem,
    result: AllocationResult,
    seeds: Sequence[int],
    *,
    workers: int = 1,
    executor: Executor | None = None,
    simulate: Simulate | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Execute the plan once per seed: every run's table, and per task its success rate.

    Parameters
    ----------
    config, problem, result
        As for `execute_plan`.
    seeds : sequence of int
        One execution per seed (`execution_seeds` gives seed + 1 ... seed + n).
    workers : int, default 1
        Processes when no `executor` is given (1: in this process).
    executor : concurrent.futures.Executor, optional
        Where the executions run (each is independent; results come back in seed order).
    simulate : callable, optional
        As for `execute_plan` (must be picklable for a process pool).

    Returns
    -------
    runs : DataFrame
        The execution tables of all runs with a ``seed`` column first and ``mission_s``.
    rates : DataFrame
        One row per task: task, team_id, runs, met, rate, low, high (the 95 % Wilson interval of
        the rate), and a last row ``all`` for the runs that met every threshold.

    Examples
    --------
    >>> import pandas as pd
    >>> runs = pd.DataFrame({"seed": [1, 1, 2, 2], "task": ["a", "b", "a", "b"], "team_id": ["1"] * 4,
    ...                      "met": [True, True, True, False]})
    >>> rate_table(runs)[["task", "runs", "met", "rate"]].to_dict("list")
    {'task': ['a', 'b', 'all'], 'runs': [2, 2, 2], 'met': [2, 1, 1], 'rate': [1.0, 0.5, 0.5]}
    """
    jobs = [(config, problem, result, int(seed), simulate) for seed in seeds]
    if executor is not None:
        outcomes = list(executor.map(_execute_one, jobs))
    elif workers > 1 and len(jobs) > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            outcomes = list(pool.map(_execute_one, jobs))
    else:
        outcomes = [_execute_one(job) for job in jobs]
    frames = []
    for seed, (table, mission) in zip(seeds, outcomes, strict=True):
        table = table.assign(mission_s=mission)
        table.insert(0, "seed", int(seed))
        frames.append(table)
    runs = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["seed", *COLUMNS])
    return runs, rate_table(runs)


def _execute_one(job: tuple[Any, ...]) -> tuple[pd.DataFrame, float]:
    """One execution (a module-level function, so a process pool can run it)."""
    config, problem, result, seed, simulate = job
    return execute_plan(config, problem, result, seed, simulate)


def rate_table(runs: pd.DataFrame, confidence: float = 0.95) -> pd.DataFrame:
    """Per task (and ``all``: every threshold of a run) runs, met, rate and the Wilson interval."""
    rows = []
    for task, group in runs.groupby("task", sort=False):
        team = str(group["team_id"].iloc[0])
        rows.append({"task": task, "team_id": team, "runs": len(group), "met": int(group["met"].sum())})
    per_run = runs.groupby("seed", sort=False)["met"].all()
    rows.append({"task": "all", "team_id": "", "runs": len(per_run), "met": int(per_run.sum())})
    table = pd.DataFrame(rows, columns=["task", "team_id", "runs", "met"])
    table["rate"] = table["met"] / table["runs"].where(table["runs"] > 0)
    low, high = wilson_interval(table["met"].to_numpy(), table["runs"].to_numpy(), confidence)
    table["low"], table["high"] = low, high
    return table


def wilson_interval(
    successes: np.ndarray, trials: np.ndarray, confidence: float = 0.95
) -> tuple[np.ndarray, np.ndarray]:
    """The Wilson score interval of success rates (two-sided, at `confidence`).

    Examples
    --------
    >>> low, high = wilson_interval(np.array([50]), np.array([50]))
    >>> round(float(low[0]), 3), float(high[0])
    (0.929, 1.0)
    """
    z = float(NormalDist().inv_cdf(0.5 + confidence / 2))
    k, n = np.asarray(successes, float), np.asarray(trials, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return np.clip(centre - half, 0.0, 1.0), np.clip(centre + half, 0.0, 1.0)
