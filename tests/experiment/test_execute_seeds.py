"""A plan executed under many seeds: per-task rates, the all-thresholds row, intervals, named errors."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from typer.testing import CliRunner

from capreq.allocate import AllocationProblem, AllocationResult
from capreq.cli import app
from capreq.config import example_config
from capreq.errors import DataError
from capreq.experiment import config_policy, execute_seeds, execution_seeds, policy_inputs, wilson_interval
from capreq.sim import trial_seed


def _plan() -> tuple[AllocationProblem, AllocationResult]:
    """One lifter serves look (10 m out), then fetch (20 m out), as in execute_plan's example."""
    nodes = np.array([10.0, 20.0, 0.0, 0.0])
    metres = np.abs(nodes[:, None] - nodes[None])
    travel = np.stack([metres / 1.0, metres / 0.5])
    problem = AllocationProblem(
        np.eye(2), np.eye(2), np.array([0, 1]), travel, np.array([[3.5, 15.0]] * 2), travel,
        np.array([1e3, 1e3]), task_names=("look", "fetch"), agent_types=("scout", "lifter"),
    )  # fmt: skip
    result = AllocationResult(
        status="optimal", objective=0.0, bound=0.0, gap=0.0, solve_seconds=0.0,
        teams=np.array([[0, 0], [1, 1]]), routes=[(1, [2, 0, 1, 3])], start_times=np.array([20.0, 43.5]),
        makespan=98.5,
    )  # fmt: skip
    return problem, result


def seeded(agent_types, task, team_counts, seed, sim, trial):
    """A stand-in simulator: look always meets its threshold, fetch only when its trial seed is even."""
    if task.name == "look":
        return SimpleNamespace(completed=True, completion_s=2.0)
    return SimpleNamespace(completed=seed % 2 == 0, completion_s=5.0 if seed % 2 == 0 else float("nan"))


def test_rates_per_task_and_all_thresholds_over_the_seeds() -> None:
    config = example_config()
    problem, result = _plan()
    seeds = list(range(10))
    runs, rates = execute_seeds(config, problem, result, seeds, simulate=seeded)
    assert runs["seed"].unique().tolist() == seeds and len(runs) == 20
    table = rates.set_index("task")
    even = sum(trial_seed(s, "fetch", "0-1", 0) % 2 == 0 for s in seeds)
    assert 0 < even < 10
    assert table.loc["look", "met"] == 10 and table.loc["fetch", "met"] == even
    assert table.loc["all", "runs"] == 10 and table.loc["all", "met"] == even
    assert table.loc["fetch", "low"] < even / 10 < table.loc["fetch", "high"]
    with ThreadPoolExecutor(2) as pool:
        _, pooled = execute_seeds(config, problem, result, seeds, simulate=seeded, executor=pool)
    assert pooled.equals(rates)


def test_execution_seeds_avoid_the_trials_seed() -> None:
    config = example_config()
    assert execution_seeds(config, 3) == [config.seed + 1, config.seed + 2, config.seed + 3]


def test_wilson_interval_known_values() -> None:
    low, high = wilson_interval(np.array([0, 25, 50]), np.array([50, 50, 50]))
    assert low[0] == 0.0 and high[2] == 1.0
    assert low[1] == pytest.approx(0.3664, abs=1e-3) and high[1] == pytest.approx(0.6336, abs=1e-3)
    assert high[0] == pytest.approx(0.0713, abs=1e-3) and low[2] == pytest.approx(0.9287, abs=1e-3)


def test_execute_without_a_model_is_a_named_error(tmp_path: Path) -> None:
    config = tmp_path / "demo.yaml"
    config.write_text(
        "experiment: demo\n"
        f"data_dir: {tmp_path}\n"
        "agent_types:\n  - {name: scout, speed_mps: 1.0, perception_range_m: 1.0}\n"
        "tasks:\n  - {name: look, kind: explore, threshold_s: 10}\n"
        "learning: {capabilities: [P], capability_mask: {}, requirement_mask: {}}\n"
        "allocation: {task_locations: {look: [15, 10]}}\n"
    )
    result = CliRunner().invoke(
        app, ["execute", str(config), "--seeds", "3", "--set", "allocation.teams=robust"]
    )
    assert result.exit_code == 2
    assert "model.json: no learned model" in " ".join(result.output.split())
    assert "Traceback" not in result.output


def test_a_policy_without_its_inputs_says_what_to_run(tmp_path: Path) -> None:
    places = {"task_locations": {"look": [15.0, 10.0], "fetch": [15.0, 20.0]}}
    config = example_config(allocation={**places, "teams": "robust"})
    assert policy_inputs(config, tmp_path) == (None, None)
    with pytest.raises(DataError, match=r"set learning\.bootstrap"):
        config_policy(config, None, None)
    with pytest.raises(DataError, match=r"set learning\.bootstrap"):  # bootstrap.json of n_boot 0
        config_policy(config, None, {"n_boot": 0, "A": [], "b": []})
