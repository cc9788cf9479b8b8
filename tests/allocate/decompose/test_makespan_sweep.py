"""The makespan sweep over the route relaxation: intervals that cover the makespans, valid bounds."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from capreq.allocate import solve_allocation
from capreq.allocate._bounds import makespan_floor
from capreq.allocate._decompose import (
    RouteRelaxation,
    dominant_routes,
    refine,
    sweep,
)
from capreq.allocate._decompose._strong import _relaxation
from capreq.allocate._search import heuristic_plan
from capreq.allocate._solve_info import SolveInfo
from capreq.allocate._teams import preprocess
from capreq.bench.allocate import random_instance
from tests.allocate.decompose.helpers import greedy_setup


@pytest.mark.parametrize("seed", [0, 1])
def test_sweep_intervals_cover_the_makespans_and_bound_the_optimum(seed: int) -> None:
    """Intervals tile [floor, horizon] without holes, and none claims more than the optimum's cost."""
    problem = random_instance(5, seed)
    pre = preprocess(problem)
    start = heuristic_plan(problem, pre, seconds=5, rng=np.random.default_rng(0))
    assert start is not None
    built = _relaxation(problem, pre, start.plan.objective, "highs", 2, 10.0, SolveInfo())
    assert built is not None and built.above is None
    floor = makespan_floor(problem, built.bounds)
    swept = sweep(built.relaxation, built.bounds.horizon, floor, start.plan.objective, 30.0)
    assert swept.complete
    tiles = sorted(swept.intervals, key=lambda iv: -iv.high)
    assert tiles[0].high == pytest.approx(built.bounds.horizon)
    for upper, lower in itertools.pairwise(tiles):
        assert lower.high == pytest.approx(upper.low)
    assert tiles[-1].low <= floor + 1e-9
    best = solve_allocation(problem, time_limit_s=30, formulation="arc")
    assert best.status == "optimal"
    holding = [iv for iv in swept.intervals if iv.low - 1e-6 <= best.makespan <= iv.high + 1e-6]
    assert all(iv.bound <= best.objective + 1e-6 for iv in holding)
    assert min(iv.bound for iv in swept.intervals) <= best.objective + 1e-6


def test_lp_integer_and_refined_sweeps_never_claim_more_than_the_relaxation() -> None:
    """Swept as LPs, as integer programs, or as LPs refined by integer solves (which only raise
    bounds), no interval claims more at a makespan t than the integer relaxation's C_d E(t) + C_t t
    (what any plan of makespan t costs at least); a makespan no interval covers is one at which the
    relaxation has no solution."""
    problem = random_instance(7, 1)
    pre, bounds, allowed, incumbent = greedy_setup(problem)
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
    pre, bounds, allowed, _ = greedy_setup(problem)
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
    pre, bounds, allowed, _ = greedy_setup(problem)
    columns = dominant_routes(problem, pre, bounds.horizon, bounds.earliest, bounds.tail, allowed)
    relaxation = RouteRelaxation(problem, pre, bounds, columns, 1)
    deadlines = np.linspace(bounds.horizon, 0.9 * bounds.horizon, 7)
    solves = 0
    while relaxation.highs.getRunTime() < 0.25 and solves < 20_000:
        assert relaxation.solve(deadlines[solves % 7], 0.2)[0] == "optimal"
        solves += 1
    assert relaxation.highs.getRunTime() >= 0.25
    assert relaxation.solve(bounds.horizon, 0.2)[0] == "optimal"
