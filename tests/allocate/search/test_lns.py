"""The plan-level large-neighbourhood search: better plans, repeatable, teams in sync."""

from __future__ import annotations

import math

import numpy as np
import pytest

from capreq.allocate._plans import schedule
from capreq.allocate._search import heuristic_plan, improve
from capreq.allocate._teams import preprocess
from capreq.bench._peers import routing_instance
from tests.allocate.helpers import line_problem


def test_the_plan_search_improves_a_route_and_repeats_itself() -> None:
    problem = routing_instance("mixed", 12, 0)
    pre = preprocess(problem)
    start = heuristic_plan(problem, pre, seconds=5, rng=np.random.default_rng(0), max_evaluations=5)
    assert start is not None
    runs = [
        improve(problem, pre, start.routes, math.inf, np.random.default_rng(3), steps=300) for _ in range(2)
    ]
    assert runs[0] is not None and runs[1] is not None
    assert runs[0][0] == runs[1][0]  # the same seed and step count give the same plan
    assert runs[0][1].objective < start.plan.objective


def test_the_team_search_keeps_teams_in_sync() -> None:
    # two tasks that each need both agents: every team member must come, and wait for the other
    problem = line_problem([10.0, -10.0, 20.0], [2.0, 2.0, 1.0], [3], [1.0], [1.0], stay=5.0, cap=3)
    pre = preprocess(problem)
    start = heuristic_plan(problem, pre, seconds=5, rng=np.random.default_rng(0))
    assert start is not None
    found = improve(problem, pre, start.routes, math.inf, np.random.default_rng(0), steps=200)
    routes, plan = found if found is not None else (start.routes, start.plan)
    assert plan.objective <= start.plan.objective
    assert plan.teams[0].tolist()[:2] == [2, 2]
    assert plan.objective == pytest.approx(schedule(problem, routes).objective)
