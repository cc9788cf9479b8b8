"""The visit floor and the reported bound against brute force, and finite when no exact model fits."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from capreq.allocate import AllocationProblem, check_plan, solve_allocation
from capreq.allocate._bounds import floor_parts
from capreq.allocate._plans import over_energy, schedule
from capreq.allocate._teams import preprocess
from capreq.bench._peers import routing_instance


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
