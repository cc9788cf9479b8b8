"""Dominant routes by labelling: the same routes as listing every order and keeping the dominant ones."""

from __future__ import annotations

import pytest

from capreq.allocate._bounds import make_bounds
from capreq.allocate._decompose import (
    dominant_orders,
    dominant_routes,
    dominant_routes_within,
    enumerate_routes,
)
from capreq.allocate._exact import edges
from capreq.allocate._teams import preprocess
from capreq.bench.allocate import case_study, random_instance
from tests.allocate.decompose.helpers import greedy_setup
from tests.allocate.helpers import line_problem


def _key(column):
    """A route's comparable content: type, task set, energy and fit (orders may tie)."""
    return column.agent_type, frozenset(column.tasks), round(column.energy, 6), round(column.need, 6)


@pytest.mark.parametrize("tasks, seed", [(0, 0), (5, 0), (5, 3), (7, 1), (9, 2)])
def test_labelling_keeps_exactly_the_dominant_orders(tasks: int, seed: int) -> None:
    """The labelled routes equal dominant_orders over every listed order, on the case study and
    random instances."""
    problem = case_study() if tasks == 0 else random_instance(tasks, seed)
    pre, bounds, allowed, _ = greedy_setup(problem)
    listed = enumerate_routes(
        problem, pre, bounds.horizon, bounds.earliest, bounds.tail, allowed, limit=1_000_000
    )
    labelled = dominant_routes(problem, pre, bounds.horizon, bounds.earliest, bounds.tail, allowed)
    assert listed is not None and labelled is not None
    assert {_key(c) for c in labelled} == {_key(c) for c in dominant_orders(listed)}
    for column in labelled:  # each route is real: its path visits its tasks once
        assert len(set(column.tasks)) == len(column.tasks)


def test_labelling_on_a_line_keeps_the_cheaper_order() -> None:
    """Tasks at 10 m and 20 m: of the two orders of both tasks only 0 -> 1 (energy 40 vs 40, but
    it finishes no later) survives; the single-task routes stay."""
    problem = line_problem([10.0, 20.0], [1.0, 1.0], [1], [1.0], [1.0])
    pre = preprocess(problem)
    bounds = make_bounds(problem, pre, None)
    allowed = [set(edges(problem, pre, None, k)) for k in range(problem.n_types)]
    labelled = dominant_routes(problem, pre, 1e4, bounds.earliest, bounds.tail, allowed)
    assert labelled is not None
    assert {c.tasks for c in labelled} == {(0,), (1,), (0, 1)}


def test_labelling_stops_past_its_limit() -> None:
    """More labels than the limit: None (the caller tries a shorter horizon), not a partial list."""
    problem = random_instance(8, 0)
    pre, bounds, allowed, _ = greedy_setup(problem)
    labelled = dominant_routes(problem, pre, bounds.horizon, bounds.earliest, bounds.tail, allowed, limit=10)
    assert labelled is None


def test_labelling_lowers_its_horizon_to_fit_the_limit() -> None:
    """Past the limit the horizon drops; what is left is exactly the labelling at the lower horizon,
    and a floor above every feasible horizon gives None."""
    problem = random_instance(10, 2)
    pre, bounds, allowed, _ = greedy_setup(problem)
    full = dominant_routes(problem, pre, bounds.horizon, bounds.earliest, bounds.tail, allowed)
    assert full is not None
    found = dominant_routes_within(
        problem, pre, bounds.horizon, bounds.earliest, bounds.tail, allowed, limit=300, lowest=0.0
    )
    assert found is not None
    columns, horizon = found
    assert horizon < bounds.horizon
    again = dominant_routes(problem, pre, horizon, bounds.earliest, bounds.tail, allowed)
    assert again is not None and {_key(c) for c in columns} == {_key(c) for c in again}
    assert all(c.need <= horizon + 1e-9 for c in columns)
    assert (
        dominant_routes_within(
            problem,
            pre,
            bounds.horizon,
            bounds.earliest,
            bounds.tail,
            allowed,
            limit=300,
            lowest=bounds.horizon - 1e-6,
        )
        is None
    )
