"""The annealing on the task order: deterministic, no worse than its seed orders, sound plans."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from capreq.allocate import check_plan
from capreq.allocate._plans import schedule
from capreq.allocate._problem import AllocationResult
from capreq.allocate._search import Greedy, heuristic_plan
from capreq.allocate._search._annealing import _seed_orders
from capreq.allocate._teams import preprocess
from capreq.bench.allocate import random_instance


@pytest.mark.parametrize("energy_model", ["agent", "type"])
def test_annealing_is_deterministic_and_beats_every_seed_order(energy_model: str) -> None:
    """Same seed, same plan; the plan is no worse than the greedy plan of any seed order."""
    problem = random_instance(12, 1)
    if energy_model == "type":  # one budget per type: the paper's reading, n_k batteries' worth
        problem = dataclasses.replace(
            problem, energy_model="type", energy_limit=problem.energy_limit * problem.fleet
        )
    pre = preprocess(problem)
    first = heuristic_plan(problem, pre, seconds=60, rng=np.random.default_rng(3))
    again = heuristic_plan(problem, pre, seconds=60, rng=np.random.default_rng(3))
    assert first is not None and again is not None
    assert first.routes == again.routes and first.plan.objective == again.plan.objective
    greedy = Greedy(problem, pre)
    seeds = [greedy.plan(order) for order in _seed_orders(problem, pre)]
    best_seed = min(schedule(problem, routes).objective for routes in seeds if routes is not None)
    assert first.plan.objective <= best_seed + 1e-9
    assert first.evaluations > len(seeds)  # the annealing really moved


def test_annealing_stops_at_its_move_budget() -> None:
    """max_evaluations bounds the work: the seed orders plus that many moves."""
    problem = random_instance(8, 0)
    pre = preprocess(problem)
    plan = heuristic_plan(problem, pre, rng=np.random.default_rng(0), max_evaluations=40)
    assert plan is not None
    assert plan.evaluations == len(_seed_orders(problem, pre)) + 40


def test_heuristic_plan_passes_the_checker() -> None:
    """The greedy + local-search plan of a 12-task bench instance is sound."""
    problem = random_instance(12, 0)
    plan = heuristic_plan(problem, preprocess(problem), seconds=0.5)
    assert plan is not None
    result = AllocationResult(
        "feasible",
        plan.plan.objective,
        np.nan,
        np.nan,
        0.0,
        plan.plan.teams,
        plan.routes,
        plan.plan.start_times,
        plan.plan.makespan,
        plan.plan.energy,
    )
    assert check_plan(problem, result) == []
