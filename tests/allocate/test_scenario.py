"""Scenario config -> AllocationProblem, plan tables, the paper's tables, and the allocate CLI."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from capreq.allocate import solve_allocation
from capreq.allocate._scenario import build_problem, paper_model, plan_tables, scenario_config
from capreq.cli import app
from capreq.config import parse_config
from capreq.errors import ConfigError, DataError
from capreq.model import CapabilityModel


def small_config(allocation: dict | None = None) -> dict:
    """Two agent types, two tasks, one capability; a scenario 10 m and 20 m from the depot."""
    return {
        "experiment": "tiny",
        "agent_types": [
            {"name": "walker", "speed_mps": 0.5, "perception_range_m": 1.0, "energy_per_m": 1.0},
            {"name": "runner", "speed_mps": 2.0, "perception_range_m": 1.0, "energy_per_m": 3.0},
        ],
        "tasks": [
            {"name": "near", "kind": "explore", "threshold_s": 30},
            {"name": "far", "kind": "explore", "threshold_s": 40},
        ],
        "learning": {
            "capabilities": ["P"],
            "capability_mask": {"P": ["walker", "runner"]},
            "requirement_mask": {"near": ["P"], "far": ["P"]},
        },
        "allocation": allocation
        if allocation is not None
        else {
            "depot": [0.0, 0.0],
            "task_locations": {"near": [10.0, 0.0], "far": [20.0, 0.0]},
            "fleet": {"walker": 2, "runner": 1},
            "energy_limit": 500.0,
            "time_weight": 1.0,
            "energy_weight": 1.0,
        },
    }


def tiny_model() -> CapabilityModel:
    """Each agent holds 1 of P; each task needs 1."""
    return CapabilityModel(
        ("walker", "runner"), ("P",), ("near", "far"), np.array([[1.0, 1.0]]), np.array([[1.0, 1.0]])
    )


def test_build_problem_from_distances_speeds_and_thresholds() -> None:
    """Travel time = distance / speed, energy = distance * energy_per_m, task time = threshold."""
    problem, scen = build_problem(parse_config(small_config()), tiny_model())
    assert problem.fleet.tolist() == [2, 1]
    assert problem.travel_time[0, 2, 1] == pytest.approx(40.0)  # depot -> far, walker at 0.5 m/s
    assert problem.travel_energy[1, 0, 1] == pytest.approx(30.0)  # near -> far, runner 3 per m
    assert problem.task_time[:, 1].tolist() == [40.0, 40.0]
    assert scen.node_names == ("near", "far", "s", "u")
    assert problem.max_team_size == 4  # sampling.max_team_size by default


@pytest.mark.parametrize(
    ("allocation", "match"),
    [
        ({"task_locations": {"near": [1, 1]}}, "no place for task"),
        ({"task_locations": {"near": [1, 1], "far": [2, 2], "moon": [3, 3]}}, "unknown task"),
        ({"task_locations": {"near": [1, 1], "far": [40, 2]}}, "outside the 30 m area"),
        ({"task_locations": {"near": [1, 1], "far": [2, 2]}, "fleet": {"flyer": 1}}, "unknown agent type"),
        ({"task_locations": {"near": [1, 1], "far": [2, 2]}, "colour": "red"}, "allocation.colour"),
    ],
)
def test_bad_scenarios_are_named(allocation: dict, match: str) -> None:
    """Unknown names, missing places and points outside the area raise ConfigError naming the field."""
    with pytest.raises(ConfigError, match=match):
        scenario_config(parse_config(small_config(allocation)))


def test_model_must_match_the_config() -> None:
    """A model for other agent types is refused by name."""
    other = CapabilityModel(("a", "b"), ("P",), ("near", "far"), np.ones((1, 2)), np.ones((1, 2)))
    with pytest.raises(DataError, match="agent types"):
        build_problem(parse_config(small_config()), other)


def test_plan_tables_follow_the_routes() -> None:
    """Plan rows per team member and one route row per leg with depart/arrive times."""
    problem, _ = build_problem(parse_config(small_config()), tiny_model())
    result = solve_allocation(problem, solver="cbc", time_limit_s=10)
    plan, routes = plan_tables(result, problem)
    assert list(plan.columns) == ["task", "agent_type", "count"]
    assert plan["count"].sum() == 2
    assert list(routes.columns) == ["agent", "agent_type", "leg", "from", "to", "depart_s", "arrive_s"]
    assert routes.groupby("agent")["from"].first().eq("s").all()
    assert routes.groupby("agent")["to"].last().eq("u").all()
    assert (routes["arrive_s"] >= routes["depart_s"]).all()


def test_paper_tables_model() -> None:
    """Tables IV-V: largebot 3 holds P = 2, ML = MH = P2 = ML2 = 1; pick heavy needs MH = 3."""
    raw = yaml.safe_load(PAPER_LIKE)
    model = paper_model(parse_config(raw))
    assert model.A[:, 4].tolist() == [2, 1, 1, 1, 1]
    assert model.b[:, 3].tolist() == [0, 0, 3, 0, 0]
    assert model.predict(np.array([[0, 0, 0, 2, 0]]), [1]).tolist() == [True]


PAPER_LIKE = (
    """
experiment: paper_like
agent_types:
"""
    + "".join(f"  - {{name: t{k}, speed_mps: 0.25, perception_range_m: 1.0}}\n" for k in range(5))
    + """
tasks:
"""
    + "".join(f"  - {{name: k{i}, kind: explore, threshold_s: 60}}\n" for i in range(5))
    + """
learning:
  capabilities: [P]
  capability_mask: {P: [t0]}
  requirement_mask: {k0: [P]}
allocation:
  task_locations: {k0: [4, 24], k1: [26, 22], k2: [24, 8], k3: [10, 10], k4: [16, 27]}
"""
)


def test_allocate_cli_with_paper_tables(tmp_path) -> None:
    """`capreq allocate CONFIG --paper-tables` prints teams, schedule and routes and a checked plan."""
    path = tmp_path / "paper_like.yaml"
    path.write_text(PAPER_LIKE)
    out = CliRunner().invoke(
        app, ["allocate", str(path), "--paper-tables", "--time-limit", "20"], env={"COLUMNS": "160"}
    )
    assert out.exit_code == 0, out.output
    assert "Teams" in out.output and "Routes" in out.output and "plan check: ok" in out.output
    missing = CliRunner().invoke(app, ["allocate", str(path)])
    assert missing.exit_code == 2 and "no learned model" in missing.output
