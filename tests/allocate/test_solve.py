"""Allocation: tiny known-answer problems on every installed solver, infeasibility, and the formulations."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from capreq.allocate import check_plan, solve_allocation
from capreq.bench.allocate import random_instance
from capreq.cli import app
from capreq.errors import DataError, InfeasibleError
from tests.allocate.helpers import SOLVERS, line_problem


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("formulation", ["strong", "paper"])
def test_one_task_needs_two_agents(solver: str, formulation: str) -> None:
    """Two agents ride 10 m out and back (energy 40), task 5 s: makespan 25, objective 65."""
    problem = line_problem([10.0], [2.0], [3], [1.0], [1.0])
    result = solve_allocation(problem, solver=solver, time_limit_s=20, formulation=formulation)
    assert result.status == "optimal"
    assert result.teams.tolist() == [[2]]
    assert result.makespan == pytest.approx(25.0, abs=1e-3)
    assert result.objective == pytest.approx(65.0, abs=1e-2)
    assert sorted(r for _, r in result.routes) == [[1, 0, 2], [1, 0, 2]]
    assert check_plan(problem, result) == []


@pytest.mark.parametrize("solver", SOLVERS)
def test_one_agent_chains_two_tasks(solver: str) -> None:
    """One agent: s -> 10 m -> 20 m -> u (or the mirror order, a tie); energy 40, makespan
    10+5+10+5+20 = 50, objective 90."""
    problem = line_problem([10.0, 20.0], [1.0, 1.0], [1], [1.0], [1.0])
    result = solve_allocation(problem, solver=solver, time_limit_s=20)
    assert result.status == "optimal"
    assert result.routes in ([(0, [2, 0, 1, 3])], [(0, [2, 1, 0, 3])])
    expected = [10.0, 25.0] if result.routes[0][1][1] == 0 else [35.0, 20.0]
    assert result.start_times.tolist() == pytest.approx(expected, abs=1e-3)
    assert result.makespan == pytest.approx(50.0, abs=1e-3)
    assert result.objective == pytest.approx(90.0, abs=1e-2)


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize(("time_weight", "expected"), [(0.01, 0), (100.0, 1)])
def test_weights_pick_slow_cheap_or_fast_costly(solver: str, time_weight: float, expected: int) -> None:
    """Type 0 is slow and frugal, type 1 fast and hungry: C_t decides which one goes."""
    problem = line_problem([10.0], [1.0], [1, 1], [0.5, 2.0], [1.0, 3.0], time_weight=time_weight)
    result = solve_allocation(problem, solver=solver, time_limit_s=20)
    assert result.status == "optimal"
    assert result.teams[:, 0].tolist() == [1 - expected, expected]


@pytest.mark.parametrize("solver", SOLVERS)
def test_per_agent_energy_splits_the_work(solver: str) -> None:
    """Chaining both tasks costs 34.1 but a battery holds 30: two agents go (energy 40)."""
    problem = line_problem(
        [(10.0, 0.0), (0.0, 10.0)], [1.0, 1.0], [2], [1.0], [1.0], limit=30.0, time_weight=0.0
    )
    result = solve_allocation(problem, solver=solver, time_limit_s=20)
    assert result.status == "optimal"
    assert len(result.routes) == 2
    assert result.energy == pytest.approx(40.0, abs=1e-3)
    typed = dataclasses.replace(problem, energy_model="type", energy_limit=np.array([100.0]))
    chained = solve_allocation(typed, solver=solver, time_limit_s=20)
    assert chained.energy == pytest.approx(20.0 + 200**0.5, abs=1e-3)
    assert check_plan(typed, chained) == [] and check_plan(problem, chained) != []


@pytest.mark.parametrize("solver", SOLVERS)
def test_zero_cost_instance_has_no_phantom_cycles(solver: str) -> None:
    """All times and energies zero: objective 0, and every task is still served from the depot."""
    problem = line_problem([0.0, 0.0, 0.0], [1.0, 1.0, 2.0], [2], [1.0], [0.0], stay=0.0)
    result = solve_allocation(problem, solver=solver, time_limit_s=20)
    assert result.has_plan and result.objective == pytest.approx(0.0, abs=1e-2)
    assert result.teams.tolist() == [[1, 1, 2]]
    assert check_plan(problem, result) == []


def test_unservable_task_is_named_with_its_capability() -> None:
    """Needs 3 agents, fleet 2: named before any solve, with the capability it falls short on."""
    problem = line_problem(
        [10.0], [3.0], [2], [1.0], [1.0], capability_names=("lift",), task_names=("heavy",)
    )
    with pytest.raises(InfeasibleError, match=r"'heavy'.*lift \(needs 3, best team reaches 2\)"):
        solve_allocation(problem)


def test_size_cap_shortfall_is_named() -> None:
    """Fleet 4 but cap 2: the cap is what binds."""
    problem = line_problem([10.0], [3.0], [4], [1.0], [1.0], cap=2)
    with pytest.raises(InfeasibleError, match="size cap 2"):
        solve_allocation(problem)


def test_joint_energy_infeasibility_names_the_energy_limit() -> None:
    """One agent, two tasks each reachable alone but not both on one battery."""
    problem = line_problem([10.0, -10.0], [1.0, 1.0], [1], [1.0], [1.0], limit=25.0, agent_types=("rover",))
    result = solve_allocation(problem, solver="cbc", time_limit_s=10)
    assert result.status == "infeasible"
    assert "energy limit" in result.message and "rover" in result.message


def test_deadline_infeasibility_names_the_horizon() -> None:
    """A deadline shorter than any way to serve both tasks with one agent."""
    problem = line_problem([10.0, -10.0], [1.0, 1.0], [1], [1.0], [1.0], horizon_s=30.0)
    result = solve_allocation(problem, solver="cbc", time_limit_s=10)
    assert result.status == "infeasible"
    assert "horizon_s = 30" in result.message


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("travel_time", np.zeros((1, 4, 4)), "travel_time must have shape"),
        ("task_time", -np.ones((1, 1)), "task_time must be non-negative"),
        ("fleet", np.array([1.5]), "fleet must be non-negative integers"),
        ("requirements", np.ones((2, 1)), "capability rows"),
    ],
)
def test_bad_input_is_named(field: str, value: np.ndarray, match: str) -> None:
    """Shapes that disagree, negative times and fractional fleets raise DataError naming the field."""
    base = line_problem([10.0], [1.0], [1], [1.0], [1.0])
    with pytest.raises(DataError, match=match):
        dataclasses.replace(base, **{field: value})


def test_time_limit_without_solution_returns_heuristic_plan() -> None:
    """A 1 s limit on a 20-task instance still returns a checked plan with status feasible."""
    problem = random_instance(20, 0)
    result = solve_allocation(problem, solver="cbc", time_limit_s=1.0, formulation="paper")
    assert result.status in ("feasible", "optimal")
    assert check_plan(problem, result) == []


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("seed", [0, 1])
def test_paper_and_default_agree_on_small_instances(solver: str, seed: int) -> None:
    """3-task bench instances: both formulations prove the same optimum, and both plans check."""
    problem = random_instance(3, seed)
    strong = solve_allocation(problem, solver=solver, time_limit_s=30)
    paper = solve_allocation(problem, solver=solver, time_limit_s=30, formulation="paper")
    assert strong.status == paper.status == "optimal"
    assert strong.objective == pytest.approx(paper.objective, rel=1e-4)
    assert check_plan(problem, strong) == [] and check_plan(problem, paper) == []


def test_heuristic_plan_over_the_type_energy_limit_is_not_returned() -> None:
    """The paper's type-level energy on a 4-task instance is infeasible: say so, return no plan."""
    problem = dataclasses.replace(random_instance(4, 0), energy_model="type")
    result = solve_allocation(problem, time_limit_s=10)
    assert result.status == "infeasible" and not result.routes
    assert "energy" in result.message


def test_bench_command_writes_every_formulation_it_was_asked_for(tmp_path) -> None:
    """`capreq bench allocate --formulations arc,strong` writes both, checked; an unknown one is named."""
    out = tmp_path / "allocate.json"
    args = [
        "bench",
        "allocate",
        "--sizes",
        "3",
        "--seeds",
        "1",
        "--time-limit",
        "10",
        "--formulations",
        "arc,strong",
        "--background-load",
        "1",
        "--out",
        str(out),
    ]
    done = CliRunner().invoke(app, args)
    assert done.exit_code == 0, done.output
    written = json.loads(out.read_text())
    assert written["meta"]["background_load"] == 1  # the load it ran under is on record
    runs = written["runs"]
    assert {(r["instance"], r["formulation"]) for r in runs} == {
        (name, form) for name in ("case_study", "random3_s0") for form in ("arc", "strong")
    }
    assert all(r["checked"] and r["status"] == "optimal" for r in runs)
    bad = CliRunner().invoke(app, [*args[:-6], "--formulations", "fast", "--out", str(out)])
    assert bad.exit_code != 0 and "--formulations" in bad.output and "'fast'" in bad.output
