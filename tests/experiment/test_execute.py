"""Executing a plan: tasks start when the whole team is there, last what the simulator says."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from capreq.allocate import AllocationProblem, AllocationResult, check_plan, solve_allocation
from capreq.config import example_config, parse_config
from capreq.experiment._execute import execute_plan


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
