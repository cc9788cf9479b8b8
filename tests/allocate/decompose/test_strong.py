"""The strong formulation: sweep and windows prove the arc optimum, and step aside where they do not apply."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from capreq.allocate import check_plan, solve_allocation
from capreq.allocate._decompose._strong import applicable
from capreq.allocate._teams import preprocess
from capreq.bench.allocate import random_instance
from tests.allocate.helpers import SOLVERS

CASES = [(solver, 5, seed) for solver in SOLVERS for seed in (1, 3)] + [("highs", 7, 1)]


@pytest.mark.parametrize(("solver", "tasks", "seed"), CASES)
def test_sweep_and_arc_model_prove_the_same_optimum(solver: str, tasks: int, seed: int) -> None:
    """The default (sweep and windows) and the single arc MILP agree; the sweep really ran."""
    problem = random_instance(tasks, seed)
    default = solve_allocation(problem, solver=solver, time_limit_s=60)
    arc = solve_allocation(problem, solver=solver, time_limit_s=60, formulation="arc")
    assert default.status == arc.status == "optimal"
    assert default.objective == pytest.approx(arc.objective, rel=1e-5)
    assert default.info.sweep_steps is not None and default.info.sweep_steps >= 1
    assert check_plan(problem, default) == []


def test_sweep_beats_a_poor_start_with_a_window_plan() -> None:
    """Started from the heuristic, this 7-task instance needs a window to reach the optimum (on seed 0
    the plan search alone now finds it)."""
    problem = random_instance(7, 1)
    result = solve_allocation(problem, time_limit_s=60)
    assert result.status == "optimal" and result.source == "milp"
    assert result.info.heuristic_objective is not None
    assert result.info.heuristic_objective > result.objective + 1e-6
    assert check_plan(problem, result) == []


def test_sweep_is_skipped_where_it_does_not_apply() -> None:
    """The paper's type-level energy and an energy-free objective go to the arc model."""
    problem = random_instance(4, 0)
    pre = preprocess(problem)
    assert applicable(problem, pre)
    roomy = np.full(problem.n_types, 2000.0)  # the type-level row needs room for a whole type
    for changed in (
        dict(energy_model="type", energy_limit=roomy),
        dict(energy_weight=0.0),
        dict(time_weight=0.0),
    ):
        other = dataclasses.replace(problem, **changed)
        assert not applicable(other, preprocess(other))
        result = solve_allocation(other, time_limit_s=10)
        assert "sweep_steps" not in result.info.to_dict()
        assert result.status in ("optimal", "feasible") and check_plan(other, result) == []


def test_same_problem_and_seed_give_the_same_plan() -> None:
    """The default solve is reproducible: routes, teams and objective repeat exactly."""
    problem = random_instance(6, 2)
    first, second = (solve_allocation(problem, time_limit_s=30, seed=3) for _ in range(2))
    assert first.routes == second.routes
    assert np.array_equal(first.teams, second.teams)
    assert first.objective == second.objective
