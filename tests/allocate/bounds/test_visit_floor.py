"""Bounds against brute force, the plan search, and the routing peers of the allocation benchmark."""

from __future__ import annotations

import importlib.util
import itertools
import math

import numpy as np
import pytest

from capreq.allocate import AllocationProblem, check_plan, solve_allocation
from capreq.allocate._bounds import floor_parts
from capreq.allocate._plans import over_energy, schedule
from capreq.allocate._search import heuristic_plan, improve
from capreq.allocate._teams import preprocess
from capreq.bench._peers import routing_instance
from tests.allocate.helpers import line_problem


def _brute_force(problem: AllocationProblem) -> float:
    """The optimum of a one-type problem whose tasks each need one agent: every split into ordered tours."""
    n, agents = problem.n_tasks, int(problem.fleet[0])
    best = math.inf
    for owner in itertools.product(range(agents), repeat=n):
        if any(owner[i] > max(owner[:i], default=-1) + 1 for i in range(n)):
            continue  # agents are interchangeable: only canonical labellings
        groups = [[i for i in range(n) if owner[i] == a] for a in range(agents)]
        for orders in itertools.product(*[itertools.permutations(g) for g in groups]):
            routes = [(0, [problem.start, *o, problem.terminal]) for o in orders if o]
            plan = schedule(problem, routes)
            if not over_energy(problem, plan):
                best = min(best, plan.objective)
    return best


CASES = [("tsp", 7, 1), ("mixed", 5, 0), ("minmax", 5, 1), ("mixed_energy", 5, 3)]


@pytest.mark.parametrize(("family", "size", "seed"), CASES)
def test_bounds_never_pass_the_brute_force_optimum(family: str, size: int, seed: int) -> None:
    problem = routing_instance(family, size, seed)
    if family != "mixed_energy":  # its batteries need all 4 agents; two keep the others' brute force small
        problem.fleet[:] = min(int(problem.fleet[0]), 2)
    optimum = _brute_force(problem)
    energy, makespan = floor_parts(problem, preprocess(problem))
    assert problem.energy_weight * energy + problem.time_weight * makespan <= optimum * (1 + 1e-9)
    result = solve_allocation(problem, time_limit_s=5)
    assert check_plan(problem, result) == []
    assert np.isfinite(result.bound) and np.isfinite(result.gap)
    assert result.bound <= optimum * (1 + 1e-6) + 1e-6
    assert result.objective >= optimum * (1 - 1e-9)


def test_the_bound_is_finite_when_no_exact_model_fits() -> None:
    problem = routing_instance("mixed", 30, 0)
    result = solve_allocation(problem, time_limit_s=1.0, heuristic_seconds=0.2)
    assert result.has_plan and check_plan(problem, result) == []
    assert np.isfinite(result.bound) and 0 < result.bound <= result.objective
    assert 0 <= result.gap < 1
    assert {"floor_bound", "local_seconds"} <= result.info.to_dict().keys()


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


@pytest.mark.skipif(
    importlib.util.find_spec("ortools") is None or importlib.util.find_spec("pyvrp") is None,
    reason="the routing peers are the [bench] extra",
)
def test_peers_solve_the_same_instance_and_are_costed_by_capreq() -> None:
    from capreq.bench.allocate import peer_summary, run_peers

    table = run_peers(["tsp", "mixed_energy"], [7], 1, 1.0, ["ortools", "pyvrp"])
    assert table["checked"].all() and table["ortools_checked"].all() and table["pyvrp_checked"].all()
    tsp = table[table["family"] == "tsp"].iloc[0]
    assert tsp["ortools_exact"] and tsp["pyvrp_exact"]
    # on 7 tasks all three find the optimum; capreq proves it, so no peer can be below its bound
    for peer in ("ortools", "pyvrp"):
        assert (table[f"{peer}_objective"] >= table["bound"] * (1 - 1e-6)).all()
    summary = peer_summary(table, ["ortools", "pyvrp"])
    assert set(summary["family"]) == {"tsp", "mixed_energy"}
    with pytest.raises(ValueError, match="unknown peer"):
        run_peers(["tsp"], [5], 1, 1.0, ["gurobi"])
