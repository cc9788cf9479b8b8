"""Route columns: listing every route within a horizon and battery, and the dominant orders."""

from __future__ import annotations

import pytest

from capreq.allocate._bounds import make_bounds
from capreq.allocate._decompose import RouteColumn, dominant_orders, enumerate_routes
from capreq.allocate._exact import edges
from capreq.allocate._teams import preprocess
from capreq.bench.allocate import random_instance
from tests.allocate.helpers import line_problem


def _routes(problem, horizon: float = 1e4):
    """Every listed route of a problem within a horizon, as (type, tasks) -> column."""
    pre = preprocess(problem)
    bounds = make_bounds(problem, pre, None)
    allowed = [set(edges(problem, pre, None, k)) for k in range(problem.n_types)]
    columns = enumerate_routes(problem, pre, horizon, bounds.earliest, bounds.tail, allowed)
    assert columns is not None
    return {(c.agent_type, c.tasks): c for c in columns}


def test_routes_of_two_tasks_on_a_line_are_every_order_of_every_subset() -> None:
    """Tasks at 10 m and 20 m, speed 1, stay 5: four routes with their energies and durations."""
    problem = line_problem([10.0, 20.0], [1.0, 1.0], [1], [1.0], [1.0])
    listed = _routes(problem)
    assert set(listed) == {(0, (0,)), (0, (1,)), (0, (0, 1)), (0, (1, 0))}
    assert listed[0, (0,)].energy == pytest.approx(20.0)
    assert listed[0, (0,)].duration == pytest.approx(25.0)
    assert listed[0, (0, 1)].duration == pytest.approx(50.0)
    assert listed[0, (1, 0)].energy == pytest.approx(40.0)


def test_energy_limit_and_horizon_drop_routes() -> None:
    """Tasks 10 m either side: a 39-unit battery keeps the two out-and-back routes only; a 30 s
    horizon on the 10 m / 20 m line keeps only the near task's route."""
    battery = _routes(line_problem([10.0, -10.0], [1.0, 1.0], [1], [1.0], [1.0], limit=39.0))
    assert set(battery) == {(0, (0,)), (0, (1,))}
    short = _routes(line_problem([10.0, 20.0], [1.0, 1.0], [1], [1.0], [1.0]), horizon=30.0)
    assert set(short) == {(0, (0,))}


def test_listing_stops_past_its_limit() -> None:
    """More routes than the limit: None (the caller falls back), not a truncated list."""
    problem = random_instance(6, 0)
    pre = preprocess(problem)
    bounds = make_bounds(problem, pre, None)
    allowed = [set(edges(problem, pre, bounds, k)) for k in range(problem.n_types)]
    listed = enumerate_routes(problem, pre, bounds.horizon, bounds.earliest, bounds.tail, allowed, limit=5)
    assert listed is None


def test_dominant_orders_keep_the_pareto_orders_of_each_task_set() -> None:
    """Of three orders of one set, the one beaten on energy and fit goes; other sets stay."""
    cols = [
        RouteColumn(0, (0, 1), 10.0, 50.0, 60.0),
        RouteColumn(0, (1, 0), 12.0, 40.0, 45.0),
        RouteColumn(0, (0, 1, 2), 5.0, 1.0, 1.0),
        RouteColumn(1, (0, 1), 11.0, 70.0, 70.0),
    ]
    cols.append(RouteColumn(0, (1, 0), 13.0, 40.0, 50.0))  # worse than the second on both
    kept = dominant_orders(cols)
    assert cols[4] not in kept and len(kept) == 4
