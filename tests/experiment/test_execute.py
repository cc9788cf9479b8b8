"""Executing a plan: tasks start when the whole team is there, last what the simulator says."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace
from typing import ClassVar

import numpy as np
import pandas as pd
import pytest

from capreq.allocate import AllocationProblem, AllocationResult, check_plan, solve_allocation
from capreq.config import example_config, parse_config
from capreq.errors import DataError
from capreq.experiment import _execute as execute_module
from capreq.experiment._execute import (
    COLUMNS,
    execute_plan,
    execute_seeds,
    execution_seeds,
    rate_table,
    wilson_interval,
)
from capreq.sim import trial_seed


def chain_setup():
    """One walker serves 'near' then 'far' (fleet 1), so 'far' starts after 'near' really ends."""
    raw = {
        "experiment": "exe",
        "agent_types": [{"name": "walker", "speed_mps": 1.0, "perception_range_m": 1.0}],
        "tasks": [
            {"name": "near", "kind": "explore", "threshold_s": 30},
            {"name": "far", "kind": "explore", "threshold_s": 40},
        ],
        "learning": {
            "capabilities": ["P"],
            "capability_mask": {"P": ["walker"]},
            "requirement_mask": {"near": ["P"], "far": ["P"]},
        },
    }
    config = parse_config(raw)
    nodes = np.array([10.0, 20.0, 0.0, 0.0])
    dist = np.abs(nodes[:, None] - nodes[None])
    problem = AllocationProblem(
        np.ones((1, 1)),
        np.ones((1, 2)),
        np.array([1]),
        dist[None],
        np.array([[30.0, 40.0]]),
        dist[None],
        np.array([1e3]),
        task_names=("near", "far"),
        agent_types=("walker",),
    )
    return config, problem, solve_allocation(problem, solver="cbc", time_limit_s=10)


def stub(durations: dict[str, float | None]):
    """A simulate_trial stand-in: fixed completion time per task (None: not completed)."""
    calls = []

    def simulate(agent_types, task, counts, seed, sim, trial):
        calls.append((task.name, tuple(counts), seed))
        value = durations[task.name]
        return SimpleNamespace(completed=value is not None, completion_s=np.nan if value is None else value)

    simulate.calls = calls
    return simulate


def test_actual_durations_shift_the_schedule() -> None:
    """near runs 25 s (plan 30), so far starts 5 s early and runs 45 s (> 40: missed)."""
    config, problem, result = chain_setup()
    assert result.routes == [(0, [2, 0, 1, 3])]
    sim = stub({"near": 25.0, "far": 45.0})
    table, mission = execute_plan(config, problem, result, seed=3, simulate=sim)
    near, far = table.set_index("task").loc["near"], table.set_index("task").loc["far"]
    assert near.start_s == pytest.approx(10.0) and near.finish_s == pytest.approx(35.0)
    assert far.start_s == pytest.approx(45.0) and far.duration_s == pytest.approx(45.0)
    assert bool(near.met) and not bool(far.met)
    assert mission == pytest.approx(45.0 + 45.0 + 20.0)
    assert [c[1] for c in sim.calls] == [(1,), (1,)]


def test_seeds_are_stable_and_failures_last_the_time_cap() -> None:
    """Same seed, same trial seeds; a trial that does not complete lasts sim.time_cap_s and fails."""
    config, problem, result = chain_setup()
    first, second = stub({"near": 20.0, "far": None}), stub({"near": 20.0, "far": None})
    table, _ = execute_plan(config, problem, result, seed=5, simulate=first)
    execute_plan(config, problem, result, seed=5, simulate=second)
    assert first.calls == second.calls
    far = table.set_index("task").loc["far"]
    assert far.duration_s == config.sim.time_cap_s and not bool(far.completed) and not bool(far.met)


def test_real_simulator_runs_the_plan() -> None:
    """The default simulator executes the plan and reports a finite mission time."""
    config, problem, result = chain_setup()
    table, mission = execute_plan(config, problem, result, seed=0)
    assert len(table) == 2 and np.isfinite(mission) and mission > 30.0


def team_setup(slow_first: bool):
    """'look' (10 m) needs the scout (1 m/s) and the lifter (0.5 m/s); the lifter then does 'fetch' (20 m).

    The scout reaches look at 10 s, the lifter at 20 s; the plan (valid by check_plan) starts look at
    20 s and fetch at 20 + 3.5 + 20 = 43.5 s. `slow_first` lists the lifter's route first.
    """
    config = example_config()
    nodes = np.array([10.0, 20.0, 0.0, 0.0])  # look, fetch, s, u
    metres = np.abs(nodes[:, None] - nodes[None])
    travel = np.stack([metres / 1.0, metres / 0.5])
    problem = AllocationProblem(
        np.array([[1.0, 1.0], [0.0, 1.0]]),  # P: both types; ML: the lifter
        np.array([[2.0, 0.0], [0.0, 1.0]]),  # look needs P 2 (both), fetch ML 1
        np.array([1, 1]),
        travel,
        np.array([[3.5, 15.0], [3.5, 15.0]]),
        travel,
        np.array([1e3, 1e3]),
        task_names=("look", "fetch"),
        agent_types=("scout", "lifter"),
    )
    routes = [(0, [2, 0, 3]), (1, [2, 0, 1, 3])]
    plan = AllocationResult(
        "optimal", 198.5, 198.5, 0.0, 0.0, np.array([[1, 0], [1, 1]]), routes[::-1] if slow_first else routes,
        np.array([20.0, 43.5]), 98.5, energy=100.0,
    )  # fmt: skip
    assert check_plan(problem, plan) == []
    return config, problem, plan


@pytest.mark.parametrize("slow_first", [False, True])
def test_a_team_task_starts_at_its_last_arrival(slow_first: bool) -> None:
    """look starts at 20 s (the lifter), not 10 s (the scout); by hand with look 2.5 s and fetch 18.5 s:
    look ends 22.5, the scout is home at 32.5; the lifter reaches fetch at 42.5, ends it at 61 and
    is home at 61 + 40 = 101 s."""
    config, problem, plan = team_setup(slow_first)
    table, mission = execute_plan(config, problem, plan, seed=0, simulate=stub({"look": 2.5, "fetch": 18.5}))
    assert table["task"].tolist() == ["look", "fetch"]
    assert table["team_id"].tolist() == ["1-1", "0-1"]
    assert table["start_s"].tolist() == pytest.approx([20.0, 42.5])
    assert table["finish_s"].tolist() == pytest.approx([22.5, 61.0])
    assert table["planned_start_s"].tolist() == [20.0, 43.5]
    assert table["met"].tolist() == [True, False]  # thresholds 3.5 s and 15 s
    assert mission == pytest.approx(101.0)


def test_the_last_agent_home_sets_the_mission_time() -> None:
    """With a long look (50 s) and a quick fetch (1 s) the lifter is still last: 70 + 20 + 1 + 40 = 131 s;
    the scout alone would be home at 80 s."""
    config, problem, plan = team_setup(slow_first=False)
    _, mission = execute_plan(config, problem, plan, seed=0, simulate=stub({"look": 50.0, "fetch": 1.0}))
    assert mission == pytest.approx(131.0)


def test_a_team_plan_on_the_real_simulator() -> None:
    """The simulator's own durations, chained by hand: look at 20 s, fetch 20 s after look ends,
    home 40 s after fetch ends (or after the 60 s time cap for a trial that does not finish)."""
    config, problem, plan = team_setup(slow_first=False)
    table, mission = execute_plan(config, problem, plan, seed=1)
    look, fetch = table.set_index("task").loc["look"], table.set_index("task").loc["fetch"]
    assert look.start_s == 20.0 and look.finish_s == 20.0 + look.duration_s
    assert fetch.start_s == pytest.approx(look.finish_s + 20.0)
    assert fetch.finish_s == pytest.approx(fetch.start_s + fetch.duration_s)
    assert mission == pytest.approx(max(fetch.finish_s + 40.0, look.finish_s + 10.0))
    assert 0 < look.duration_s <= config.sim.time_cap_s and 0 < fetch.duration_s <= config.sim.time_cap_s


# ---- each rule of the execution on its own (known answers a one-line bug would change) --------
def recorder(durations: dict[str, object]):
    """A simulate_trial stand-in that records every argument; a value may be a whole record."""
    calls: list[tuple] = []

    def simulate(agent_types, task, counts, seed, sim, trial):
        calls.append((agent_types, task.name, counts, seed, sim, trial))
        value = durations[task.name]
        if isinstance(value, SimpleNamespace):
            return value
        return SimpleNamespace(completed=value is not None, completion_s=np.nan if value is None else value)

    return simulate, calls


def test_each_task_runs_trial_zero_of_its_teams_seed_with_the_configs_types_and_sim() -> None:
    config, problem, plan = team_setup(slow_first=False)
    simulate, calls = recorder({"look": 3.5, "fetch": 15.0})
    table, _ = execute_plan(config, problem, plan, seed=7, simulate=simulate)
    assert calls == [
        (config.agent_types, "look", [1, 1], trial_seed(7, "look", "1-1", 0), config.sim, 0),
        (config.agent_types, "fetch", [0, 1], trial_seed(7, "fetch", "0-1", 0), config.sim, 0),
    ]
    assert all(type(c) is int for call in calls for c in call[2])
    # a duration equal to the threshold meets it
    assert table["met"].tolist() == [True, True] and table["completed"].tolist() == [True, True]
    assert table["threshold_s"].tolist() == [3.5, 15.0] and list(table.columns) == COLUMNS
    assert table["duration_s"].tolist() == [3.5, 15.0]


def test_a_trial_that_is_not_completed_or_not_finite_lasts_the_time_cap() -> None:
    config, problem, plan = team_setup(slow_first=False)
    cap = float(config.sim.time_cap_s)
    for look in (
        SimpleNamespace(completed=True, completion_s=np.inf),
        SimpleNamespace(completed=False, completion_s=1.0),
        SimpleNamespace(completion_s=1.0),  # no `completed`: not completed
    ):
        simulate, _ = recorder({"look": look, "fetch": 1.0})
        table, mission = execute_plan(config, problem, plan, seed=0, simulate=simulate)
        row = table.iloc[0]
        assert row["duration_s"] == cap and row["finish_s"] == 20.0 + cap
        assert not row["met"] and not row["completed"]
        assert mission == 20.0 + cap + 20.0 + 1.0 + 40.0


def test_an_agent_sent_straight_home_is_not_waited_for() -> None:
    config, problem, plan = team_setup(slow_first=False)
    idle = dataclasses.replace(plan, routes=[*plan.routes, (0, [2, 3])])
    simulate, _ = recorder({"look": 2.5, "fetch": 18.5})
    table, mission = execute_plan(config, problem, idle, seed=0, simulate=simulate)
    assert table["start_s"].tolist() == [20.0, 42.5] and mission == 101.0


def test_a_plan_without_a_plan_a_foreign_task_or_a_cycle_is_a_named_error() -> None:
    config, problem, plan = team_setup(slow_first=False)
    simulate, _ = recorder({"look": 1.0, "fetch": 1.0})
    none = dataclasses.replace(plan, status="infeasible")
    with pytest.raises(DataError, match=r"^cannot execute a result with status 'infeasible'$"):
        execute_plan(config, problem, none, seed=0, simulate=simulate)
    foreign = dataclasses.replace(problem, task_names=("look", "carry"))
    with pytest.raises(DataError, match=r"^plan task 'carry' is not a task of config 'demo'$"):
        execute_plan(config, foreign, plan, seed=0, simulate=simulate)
    cycle = dataclasses.replace(plan, routes=[(0, [2, 0, 1, 3]), (1, [2, 1, 0, 3])])
    with pytest.raises(DataError, match=r"^plan routes visit tasks \[0, 1\] in a cycle$"):
        execute_plan(config, problem, cycle, seed=0, simulate=simulate)


def test_the_route_order_puts_every_agents_earlier_task_first() -> None:
    _, problem, _ = chain_setup()
    routes = [(0, [2, 1, 0, 3])]  # far first, then near
    assert execute_module._route_order(problem, routes) == [1, 0]
    assert execute_module._route_order(problem, [(0, [2, 0, 1, 3])]) == [0, 1]


def test_execution_seeds_follow_the_configs_seed() -> None:
    config, _, _ = chain_setup()
    assert execution_seeds(config, 0) == []
    assert execution_seeds(config.model_copy(update={"seed": 10}), 2) == [11, 12]


def seeded(agent_types, task, counts, seed, sim, trial):
    """A picklable stand-in: look takes 2 s, fetch 10 s or 20 s by its seed's parity (threshold 15)."""
    if task.name == "look":
        return SimpleNamespace(completed=True, completion_s=2.0)
    return SimpleNamespace(completed=True, completion_s=10.0 if seed % 2 == 0 else 20.0)


class Pool:
    """Stands in for a process pool: maps in this process, remembers its size."""

    made: ClassVar[list[int]] = []  # the sizes asked for

    def __init__(self, max_workers: int) -> None:
        Pool.made.append(max_workers)

    def __enter__(self) -> Pool:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def map(self, fn, jobs):
        return map(fn, jobs)


def test_executions_run_in_a_pool_only_for_several_workers_and_seeds(monkeypatch) -> None:
    config, problem, plan = team_setup(slow_first=False)
    Pool.made = []
    monkeypatch.setattr(execute_module, "ProcessPoolExecutor", Pool)
    runs, rates = execute_seeds(config, problem, plan, [4, 5, 6], workers=3, simulate=seeded)
    assert Pool.made == [3]
    single, _ = execute_seeds(config, problem, plan, [4], workers=3, simulate=seeded)
    serial, serial_rates = execute_seeds(config, problem, plan, [4, 5, 6], workers=1, simulate=seeded)
    assert Pool.made == [3] and runs.equals(serial) and rates.equals(serial_rates)
    assert list(runs.columns) == ["seed", *COLUMNS, "mission_s"]
    assert runs["seed"].tolist() == [4, 4, 5, 5, 6, 6] and runs["seed"].dtype == np.int64
    even = [trial_seed(s, "fetch", "0-1", 0) % 2 == 0 for s in (4, 5, 6)]
    finish = [20.0 + 2.0 + 20.0 + (10.0 if e else 20.0) for e in even]
    assert runs.loc[runs["task"] == "fetch", "finish_s"].tolist() == finish
    assert runs["mission_s"].tolist() == [f + 40.0 for f in finish for _ in range(2)]
    assert single["seed"].tolist() == [4, 4]


def test_no_seeds_give_an_empty_table_and_an_all_row_of_no_runs() -> None:
    config, problem, plan = team_setup(slow_first=False)
    runs, rates = execute_seeds(config, problem, plan, [], simulate=seeded)
    assert list(runs.columns) == ["seed", *COLUMNS] and len(runs) == 0
    assert rates["task"].tolist() == ["all"] and rates["runs"].tolist() == [0]
    assert np.isnan(rates["rate"].iloc[0])


def test_the_rate_table_counts_runs_met_and_a_wilson_interval_at_the_confidence() -> None:
    runs = pd.DataFrame(
        {
            "seed": [1, 1, 2, 2, 3, 3],
            "task": ["b", "a", "b", "a", "b", "a"],
            "team_id": ["0-1", "1-0"] * 3,
            "met": [True, True, False, True, True, False],
        }
    )
    table = rate_table(runs, confidence=0.9)
    assert table[["task", "team_id", "runs", "met"]].values.tolist() == [
        ["b", "0-1", 3, 2],
        ["a", "1-0", 3, 2],
        ["all", "", 3, 1],
    ]
    assert table["rate"].tolist() == pytest.approx([2 / 3, 2 / 3, 1 / 3])
    low, high = wilson_interval(np.array([2, 2, 1]), np.array([3, 3, 3]), 0.9)
    assert table["low"].tolist() == low.tolist() and table["high"].tolist() == high.tolist()
    assert rate_table(runs)["low"].iloc[0] < table["low"].iloc[0]  # 95 % is wider than 90 %


def test_wilson_intervals_at_ninety_per_cent_and_without_trials() -> None:
    low, high = wilson_interval(np.array([25, 3, 0]), np.array([50, 10, 0]), 0.9)
    assert low[:2].tolist() == pytest.approx([0.386716, 0.126877], abs=1e-6)
    assert high[:2].tolist() == pytest.approx([0.613284, 0.558300], abs=1e-6)
    assert np.isnan(low[2]) and np.isnan(high[2])
    low, high = wilson_interval(np.array([3]), np.array([10]))
    assert (low[0], high[0]) == pytest.approx((0.107791, 0.603222), abs=1e-6)


def test_two_workers_and_two_seeds_are_enough_for_a_pool_and_one_is_the_default(monkeypatch) -> None:
    config, problem, plan = team_setup(slow_first=False)
    Pool.made = []
    monkeypatch.setattr(execute_module, "ProcessPoolExecutor", Pool)
    runs, _ = execute_seeds(config, problem, plan, [4, 5], simulate=seeded)
    assert Pool.made == []  # one worker unless asked
    pooled, _ = execute_seeds(config, problem, plan, [4, 5], workers=2, simulate=seeded)
    assert Pool.made == [2] and pooled.equals(runs)
    assert runs.index.tolist() == [0, 1, 2, 3]  # one index over all runs


def test_the_wilson_bounds_stay_in_zero_one_and_zero_runs_warn_of_nothing() -> None:
    import warnings

    # unclipped, 0 of 21 gives a lower bound of -1.4e-17 and 9 of 9 an upper one of 1 + 2.2e-16
    low, high = wilson_interval(np.array([0, 9]), np.array([21, 9]))
    assert low[0] == 0.0 and high[1] == 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        low, high = wilson_interval(np.array([0]), np.array([0]))
    assert np.isnan(low[0]) and np.isnan(high[0])


def test_a_single_run_has_a_rate_and_a_plan_serving_nothing_ends_at_zero() -> None:
    runs = pd.DataFrame({"seed": [1], "task": ["a"], "team_id": ["1-0"], "met": [True]})
    assert rate_table(runs)["rate"].tolist() == [1.0, 1.0]
    config, problem, plan = team_setup(slow_first=False)
    idle = dataclasses.replace(problem, requirements=np.zeros_like(problem.requirements))
    nothing = dataclasses.replace(plan, teams=np.zeros_like(plan.teams), routes=[])
    table, mission = execute_plan(config, idle, nothing, seed=0, simulate=seeded)
    assert len(table) == 0 and list(table.columns) == COLUMNS and mission == 0.0
