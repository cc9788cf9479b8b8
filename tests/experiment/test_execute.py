"""Executing a plan: tasks start when the whole team is there, last what the simulator says."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from capreq.allocate import AllocationProblem, solve_allocation
from capreq.config import parse_config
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
