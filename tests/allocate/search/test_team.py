"""The team engine of the plan search: ruins, whole-team insertion, the schedule's tails."""

from __future__ import annotations

import math

import numpy as np
import pytest

from capreq.allocate import AllocationResult, check_plan
from capreq.allocate._plans import schedule
from capreq.allocate._search import heuristic_plan, improve
from capreq.allocate._search._engine import MAX_RUIN
from capreq.allocate._search._team import RUINS, Team
from capreq.allocate._teams import preprocess
from capreq.bench._fleet import with_known_batteries
from capreq.bench.allocate import random_instance
from capreq.status import SolverStatus
from tests.allocate.helpers import line_problem


def _engine(m: int, seed: int) -> tuple[Team, list[list[int]]]:
    """The team engine of a fleet instance and the tours of its heuristic plan."""
    problem, _ = with_known_batteries(random_instance(m, seed))
    pre = preprocess(problem)
    start = heuristic_plan(problem, pre, seconds=30, rng=np.random.default_rng(0), max_evaluations=20)
    assert start is not None
    types = [k for k, n in enumerate(problem.fleet) for _ in range(int(n))]
    engine = Team(problem, pre, types, None)
    tours = engine.assign(start.routes)
    assert tours is not None
    return engine, tours


def _result(engine: Team, tours: list[list[int]]) -> AllocationResult:
    """The tours as a result check_plan can read."""
    p = engine.problem
    routes = [(engine.types[a], [p.start, *t, p.terminal]) for a, t in enumerate(tours) if t]
    plan = schedule(p, routes)
    return AllocationResult(
        SolverStatus.FEASIBLE,
        plan.objective,
        np.nan,
        np.nan,
        0.0,
        plan.teams,
        routes,
        plan.start_times,
        plan.makespan,
        plan.energy,
    )


def test_the_tails_reach_the_makespan_from_every_task() -> None:
    engine, tours = _engine(12, 0)
    timed = engine.timeline(tours)
    assert timed is not None
    tail = engine._tails(tours, timed)
    ends = [timed.start[i] + tail[i] for i in timed.order]
    assert max(ends) == pytest.approx(timed.makespan)  # the critical path runs through some task
    assert all(e <= timed.makespan + 1e-6 for e in ends)


@pytest.mark.parametrize("kind", RUINS)
def test_each_ruin_takes_served_tasks_out_of_every_tour(kind: str) -> None:
    engine, tours = _engine(12, 1)
    tasks = engine.served(tours)
    removed = engine.ruin_by(kind, tours, tasks, np.random.default_rng(4))
    assert 1 <= len(removed) <= MAX_RUIN and len(set(removed)) == len(removed)
    assert set(removed) <= set(tasks)
    assert not set(removed) & {i for tour in tours for i in tour}


def test_recreate_puts_every_task_back_with_a_valid_team_in_sync() -> None:
    engine, tours = _engine(12, 2)
    rng = np.random.default_rng(5)
    for _ in range(5):
        removed = engine.ruin(tours, engine.served(tours), rng)
        assert engine.recreate(tours, removed, rng)
        assert engine.served(tours) == list(range(engine.problem.n_tasks))
        result = _result(engine, tours)
        assert check_plan(engine.problem, result) == []
        assert engine.cost(tours) == pytest.approx(result.objective)


def test_a_two_member_task_goes_where_the_team_costs_least() -> None:
    # the far task needs both agents, each near one needs one agent: every pair of places, by brute force
    problem = line_problem(
        [10.0, -10.0, 30.0, 12.0], [1.0, 1.0, 2.0, 1.0], [2], [1.0], [1.0], stay=5.0, cap=2
    )
    engine = Team(problem, preprocess(problem), [0, 0], None)
    tours = [[0, 3], [1]]
    options = []
    for p in range(3):
        for q in range(2):
            trial = [list(tours[0]), list(tours[1])]
            trial[0].insert(p, 2)
            trial[1].insert(q, 2)
            options.append(engine.cost(trial))
    assert engine.recreate(tours, [2], np.random.default_rng(0))
    assert [2 in tour for tour in tours] == [True, True]
    assert engine.cost(tours) == pytest.approx(min(c for c in options if c is not None))


def test_the_team_search_finds_better_checked_plans_and_repeats_itself() -> None:
    engine, tours = _engine(16, 0)
    problem, pre = engine.problem, engine.pre
    routes = [(engine.types[a], [problem.start, *t, problem.terminal]) for a, t in enumerate(tours) if t]
    start = schedule(problem, routes).objective
    runs = [improve(problem, pre, routes, math.inf, np.random.default_rng(1), steps=120) for _ in range(2)]
    assert runs[0] is not None and runs[1] is not None
    assert runs[0][0] == runs[1][0]
    assert runs[0][1].objective < start
    found = engine.assign(runs[0][0])
    assert found is not None and check_plan(problem, _result(engine, found)) == []
