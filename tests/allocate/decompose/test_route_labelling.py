"""Dominant routes by labelling, the LP sweep and its integer refinement: same routes as listing every
order, valid bounds."""

from __future__ import annotations

import numpy as np
import pytest

from capreq.allocate._bounds import make_bounds, makespan_floor
from capreq.allocate._decompose import (
    RouteRelaxation,
    dominant_orders,
    dominant_routes,
    dominant_routes_within,
    enumerate_routes,
    refine,
    sweep,
)
from capreq.allocate._exact import edges
from capreq.allocate._search import heuristic_plan
from capreq.allocate._teams import preprocess
from capreq.bench.allocate import case_study, random_instance
from tests.allocate.helpers import line_problem


def _setup(problem):
    """Preprocessing, bounds from the greedy plan, and the allowed edges per type."""
    pre = preprocess(problem)
    start = heuristic_plan(problem, pre, rng=np.random.default_rng(0))
    bounds = make_bounds(problem, pre, start.plan.objective)
    allowed = [set(edges(problem, pre, bounds, k)) for k in range(problem.n_types)]
    return pre, bounds, allowed, start.plan.objective


def _key(column):
    """A route's comparable content: type, task set, energy and fit (orders may tie)."""
    return column.agent_type, frozenset(column.tasks), round(column.energy, 6), round(column.need, 6)


@pytest.mark.parametrize("tasks, seed", [(0, 0), (5, 0), (5, 3), (7, 1), (9, 2)])
def test_labelling_keeps_exactly_the_dominant_orders(tasks: int, seed: int) -> None:
    """The labelled routes equal dominant_orders over every listed order, on the case study and
    random instances."""
    problem = case_study() if tasks == 0 else random_instance(tasks, seed)
    pre, bounds, allowed, _ = _setup(problem)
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
    pre, bounds, allowed, _ = _setup(problem)
    labelled = dominant_routes(problem, pre, bounds.horizon, bounds.earliest, bounds.tail, allowed, limit=10)
    assert labelled is None


def test_lp_integer_and_refined_sweeps_never_claim_more_than_the_relaxation() -> None:
    """Swept as LPs, as integer programs, or as LPs refined by integer solves (which only raise
    bounds), no interval claims more at a makespan t than the integer relaxation's C_d E(t) + C_t t
    (what any plan of makespan t costs at least); a makespan no interval covers is one at which the
    relaxation has no solution."""
    problem = random_instance(7, 1)
    pre, bounds, allowed, incumbent = _setup(problem)
    columns = dominant_routes(problem, pre, bounds.horizon, bounds.earliest, bounds.tail, allowed)
    floor = makespan_floor(problem, bounds)
    relaxation = RouteRelaxation(problem, pre, bounds, columns, 1)
    swept = {
        integer: sweep(
            RouteRelaxation(problem, pre, bounds, columns, 1, integer=integer),
            bounds.horizon,
            floor,
            incumbent,
            30.0,
        )
        for integer in (True, False)
    }
    assert not swept[False].proposals  # an LP step has no routes to propose
    assert swept[True].proposals
    refined = sweep(relaxation, bounds.horizon, floor, incumbent, 30.0)
    lp_bounds = [iv.bound for iv in refined.intervals]
    proposals = refine(relaxation, refined.intervals, incumbent, 30.0)
    assert proposals
    assert all(iv.bound >= before - 1e-9 for iv, before in zip(refined.intervals, lp_bounds, strict=True))
    swept["refined"] = refined

    def bound_at(kind: bool | str, makespan: float) -> float:
        cover = [iv.bound for iv in swept[kind].intervals if iv.low - 1e-9 <= makespan <= iv.high + 1e-9]
        if not cover:
            assert relaxation.integer_twin().solve(makespan, 10.0)[0] == "infeasible", makespan
            return np.inf
        return max(cover)

    for makespan in np.linspace(floor, bounds.horizon, 25):
        state, energy, _, _ = relaxation.integer_twin().solve(makespan, 10.0)
        least = (
            np.inf if state != "optimal" else problem.energy_weight * energy + problem.time_weight * makespan
        )
        for kind in (True, False, "refined"):
            assert bound_at(kind, makespan) <= least + 1e-6


def test_restricted_integer_proposal_gives_routes_that_cover_every_team() -> None:
    """propose() over the 40 routes of least reduced cost returns routes whose type counts meet some
    team of every task."""
    problem = random_instance(7, 1)
    pre, bounds, allowed, _ = _setup(problem)
    columns = dominant_routes(problem, pre, bounds.horizon, bounds.earliest, bounds.tail, allowed)
    relaxation = RouteRelaxation(problem, pre, bounds, columns, 1)
    routes = relaxation.propose(bounds.horizon, seconds=10.0, keep=40)
    assert routes
    counts = np.zeros((problem.n_types, problem.n_tasks), dtype=int)
    for k, path in routes:
        for task in path[1:-1]:
            counts[k, task] += 1
    for task in range(problem.n_tasks):
        assert any((counts[:, task] >= team).all() for team in pre.teams[task]), f"task {task} uncovered"


def test_lp_steps_keep_their_time_limit_after_many_solves() -> None:
    """HiGHS holds an LP to its time limit on the model's total run time: after more than 0.2 s of
    earlier solves, a 0.2 s step must still solve (it stopped at once before the offset)."""
    problem = random_instance(7, 1)
    pre, bounds, allowed, _ = _setup(problem)
    columns = dominant_routes(problem, pre, bounds.horizon, bounds.earliest, bounds.tail, allowed)
    relaxation = RouteRelaxation(problem, pre, bounds, columns, 1)
    deadlines = np.linspace(bounds.horizon, 0.9 * bounds.horizon, 7)
    solves = 0
    while relaxation.highs.getRunTime() < 0.25 and solves < 20_000:
        assert relaxation.solve(deadlines[solves % 7], 0.2)[0] == "optimal"
        solves += 1
    assert relaxation.highs.getRunTime() >= 0.25
    assert relaxation.solve(bounds.horizon, 0.2)[0] == "optimal"


def test_labelling_lowers_its_horizon_to_fit_the_limit() -> None:
    """Past the limit the horizon drops; what is left is exactly the labelling at the lower horizon,
    and a floor above every feasible horizon gives None."""
    problem = random_instance(10, 2)
    pre, bounds, allowed, _ = _setup(problem)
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
