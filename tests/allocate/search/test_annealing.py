"""The greedy insertion and the annealing on its task order."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from capreq.allocate._plans import schedule
from capreq.allocate._search import Greedy, heuristic_plan
from capreq.allocate._search._annealing import _seed_orders
from capreq.allocate._teams import preprocess
from capreq.bench.allocate import random_instance
from tests.allocate.helpers import line_problem


def test_greedy_on_a_line_sends_one_agent_through_both_tasks() -> None:
    """Two tasks at 10 m and 20 m, one agent: it serves them in the given order and comes home."""
    problem = line_problem([10.0, 20.0], [1.0, 1.0], [1], [1.0], [1.0])
    greedy = Greedy(problem, preprocess(problem))
    s, u = problem.start, problem.terminal
    assert greedy.plan([0, 1]) == [(0, [s, 0, 1, u])]
    assert greedy.plan([1, 0]) == [(0, [s, 1, 0, u])]


def test_greedy_respects_the_battery() -> None:
    """A battery too small to chain both tasks makes the greedy fail rather than overrun it."""
    problem = line_problem([10.0, -10.0], [1.0, 1.0], [1], [1.0], [1.0], limit=39.0)
    assert Greedy(problem, preprocess(problem)).plan([0, 1]) is None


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
