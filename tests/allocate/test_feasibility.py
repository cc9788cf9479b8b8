"""Feasibility decided: proved infeasible with the type named, or "undecided" when the time runs out."""

from __future__ import annotations

import numpy as np

from capreq.allocate import _solve as solve_module
from capreq.allocate import check_plan, solve_allocation
from capreq.bench._fleet import cut_deadline, known_plan, minimal_teams, with_known_batteries
from capreq.bench.allocate import instances, random_instance
from capreq.commands._allocation import status_lines
from capreq.status import SolverStatus


def test_fleet_instances_are_feasible_by_construction() -> None:
    problem, plan = with_known_batteries(random_instance(12, 0))
    assert check_plan(problem, plan) == []
    assert np.all(problem.energy_limit < 150.0)  # tighter than the random family's batteries
    result = solve_allocation(problem, time_limit_s=10)
    assert result.has_plan and check_plan(problem, result) == []
    assert result.objective <= plan.objective * (1 + 1e-9)  # the solve starts no worse than the known plan
    assert result.bound <= result.objective


def test_known_plan_uses_minimal_teams() -> None:
    problem = random_instance(6, 1)
    plan = known_plan(problem)
    for i in range(problem.n_tasks):
        teams = minimal_teams(problem, i)
        assert any(np.array_equal(plan.teams[:, i], t) for t in teams)


def test_a_deadline_instance_is_proved_infeasible_naming_the_type() -> None:
    problem, _ = with_known_batteries(random_instance(20, 0))
    cut = cut_deadline(problem)
    assert cut is not None and cut_deadline(with_known_batteries(random_instance(6, 0))[0]) is None
    late, why = cut
    result = solve_allocation(late, time_limit_s=10)
    assert result.status == SolverStatus.INFEASIBLE and result.info.feasibility == "infeasible"
    name = why.split("force ")[1].split(" hold")[0]
    assert f"horizon_s = {late.horizon_s:g} s: {name}'s tasks" in result.message
    assert result.info.diagnosis and name in result.info.diagnosis[0]
    lines = status_lines(result)
    assert lines[0].endswith("infeasible: no plan exists") and lines[1] == result.message
    assert lines[2].startswith(f"would need: {name}: a deadline of at least")


def test_the_fleet_family_names_its_instances() -> None:
    names = [case.name for case in instances([6, 20], 2, "fleet")]
    assert names == ["case_study", "fleet6_s0", "fleet6_s1", "fleet20_s0", "deadline20_s0", "fleet20_s1"]
    assert [case.expected for case in instances([20], 1, "fleet")] == ["feasible", "feasible", "infeasible"]


def test_no_plan_and_no_proof_is_undecided(monkeypatch) -> None:
    """With the plan search and the exact models out of the way, the time runs out undecided."""
    problem = random_instance(8, 0)
    monkeypatch.setattr(solve_module, "heuristic_plan", lambda *a, **k: None)
    monkeypatch.setattr(solve_module, "_fits", lambda *a, **k: False)
    result = solve_allocation(problem, time_limit_s=2)
    assert result.status == SolverStatus.NO_SOLUTION and result.info.feasibility == "undecided"
    assert result.message.startswith("undecided: no plan found within the time limit")
    proved = max(result.info.assignment_bound, result.info.flow_bound)  # the best bound run before the search
    assert np.isfinite(result.bound) and result.bound == proved
    assert "undecided" in status_lines(result)[0]
