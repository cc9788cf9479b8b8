"""The arc model's agent layer: added when the relaxed per-agent energy row is not enough."""

from __future__ import annotations

import graphlib
import itertools

import numpy as np
import pytest

from capreq.allocate import AllocationProblem, check_plan, solve_allocation


def cheapest_routes(problem: AllocationProblem) -> float:
    """Least total energy of one type's agents, by brute force over every route of every agent.

    Each agent takes an ordered subset of the tasks within its battery; the routes together must
    give each task its team (needs are agent counts here) without agents waiting on each other in
    a cycle. Only for tiny instances with time_weight 0 and one capability of 1 per agent.
    """
    s, u, tasks = problem.start, problem.terminal, range(problem.n_tasks)
    routes = [
        [s, *order, u] for k in range(problem.n_tasks + 1) for order in itertools.permutations(tasks, k)
    ]
    energy = {tuple(r): sum(problem.travel_energy[0, a, b] for a, b in itertools.pairwise(r)) for r in routes}
    usable = [r for r in routes if energy[tuple(r)] <= problem.energy_limit[0] * (1 + 1e-9)]
    need = problem.requirements[0]
    best = np.inf
    for combo in itertools.combinations_with_replacement(usable, int(problem.fleet[0])):
        visits = np.zeros(problem.n_tasks)
        for r in combo:
            visits[r[1:-1]] += 1
        if np.any(visits < need) or sum(energy[tuple(r)] for r in combo) >= best:
            continue
        order = graphlib.TopologicalSorter({b: {a} for r in combo for a, b in itertools.pairwise(r[1:-1])})
        try:
            order.prepare()
        except graphlib.CycleError:
            continue
        best = sum(energy[tuple(r)] for r in combo)
    return float(best)


def test_agent_layer_when_the_relaxed_energy_row_is_not_enough() -> None:
    """A fleet of 3 with tight batteries: the type-level flow has no per-agent split, so the agent
    layer is added; its optimum is the cheapest of all ways to route three agents (brute force)."""
    pts = np.array([[-4.768, -4.03], [6.285, -8.162], [2.002, 4.571], [-6.242, -8.897]])
    nodes = np.vstack([pts, [[0.0, 0.0]], [[0.0, 0.0]]])
    dist = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)[None]
    problem = AllocationProblem(
        np.ones((1, 1)),
        np.array([[2.0, 1.0, 1.0, 2.0]]),
        np.array([3]),
        dist,
        np.ones((1, 4)),
        dist,
        np.array([29.07]),
        energy_weight=1.0,
        time_weight=0.0,
    )
    strong = solve_allocation(problem, time_limit_s=30)
    assert strong.info.agent_layer is True
    assert strong.status == "optimal"
    assert strong.objective == pytest.approx(cheapest_routes(problem), abs=2e-2)
    assert check_plan(problem, strong) == []
