"""The sweep algorithm's orders find plans where tight batteries defeat the other seed orders."""

from __future__ import annotations

import numpy as np

from capreq.allocate import _solve as solve_module
from capreq.allocate import check_plan, solve_allocation
from capreq.allocate._search import heuristic_plan
from capreq.allocate._search._annealing import _bearing, _seed_orders, _swept
from capreq.allocate._search._greedy import Greedy
from capreq.allocate._teams import preprocess
from capreq.bench._fleet import with_known_batteries
from capreq.bench.allocate import random_instance


def test_bearing_orders_find_a_plan_the_other_orders_miss() -> None:
    problem, _ = with_known_batteries(random_instance(30, 1))
    pre = preprocess(problem)
    plain = Greedy(problem, pre)
    orders = _seed_orders(problem, pre)
    assert not any(plain.plan(order) for order in orders[:6])  # by distance, length, index: none fits
    swept = _swept(problem, pre)
    assert swept is not None
    found = heuristic_plan(problem, pre, max_evaluations=0)
    assert found is not None and found.plan.objective <= swept[0] + 1e-9


def test_bearing_is_the_angle_around_the_depot_on_euclidean_legs() -> None:
    problem = random_instance(9, 0)
    order = np.argsort(_bearing(problem), kind="stable")
    rng = np.random.default_rng([9, 0])  # random_instance's places
    points = rng.uniform(0.0, 30.0, size=(9, 2)) - np.array([15.0, 0.0])
    angles = np.arctan2(points[:, 1], points[:, 0])
    rotated = np.argsort(angles)
    # up to a rotation and a reflection the two orders are the same cycle
    cycles = [np.roll(rotated, r) for r in range(9)] + [np.roll(rotated[::-1], r) for r in range(9)]
    assert any(np.array_equal(order, c) for c in cycles)


def test_without_an_exact_model_the_search_runs_on(monkeypatch) -> None:
    problem, known = with_known_batteries(random_instance(12, 0))
    monkeypatch.setattr(solve_module, "_fits", lambda *a, **k: False)
    result = solve_allocation(problem, time_limit_s=20)
    assert result.has_plan and check_plan(problem, result) == []
    assert result.info.search_rounds is not None and result.info.search_rounds >= 1
    assert result.objective <= min(result.info.heuristic_objective, known.objective) + 1e-9
