"""Plans from relaxed route sets: put every agent's tasks in one global order, then improve the order.

The route relaxation ignores synchronisation, so its routes may visit shared tasks in crossing orders
(two agents waiting on each other) or make partners wait long. Keeping each agent's tasks but visiting
them in one global task order makes the plan schedulable (precedences follow the order, so they form
no cycle); a swap/move local search on that order then trades energy against waiting.
"""

from __future__ import annotations

import itertools

import numpy as np

from capreq.allocate._plans import Route, Schedule, route_energy, schedule
from capreq.allocate._problem import TOL, AllocationProblem
from capreq.allocate._search import neighbour_order


def repair(
    problem: AllocationProblem, routes: list[Route], rng: np.random.Generator, evaluations: int = 400
) -> tuple[list[Route], Schedule] | None:
    """The best plan found by ordering the relaxed routes' tasks globally; None if none fits."""
    order = _first_order(problem, routes)
    best = _evaluate(problem, routes, order)
    stall = 0
    for _ in range(evaluations):
        if stall > 4 * problem.n_tasks:
            break
        candidate = neighbour_order(order, rng)
        plan = _evaluate(problem, routes, candidate)
        if plan is not None and (best is None or plan[1].objective < best[1].objective - TOL):
            best, order, stall = plan, candidate, 0
        else:
            stall += 1
    return best


def _first_order(problem: AllocationProblem, routes: list[Route]) -> list[int]:
    """Tasks by the latest time any relaxed route reaches them (no waiting), ties by index."""
    reach = np.zeros(problem.n_tasks)
    for k, path in routes:
        clock = 0.0
        for a, b in itertools.pairwise(path):
            stay = problem.task_time[k, a] if a < problem.n_tasks else 0.0
            clock += stay + problem.travel_time[k, a, b]
            if b < problem.n_tasks:
                reach[b] = max(reach[b], clock)
    return [int(i) for i in np.argsort(reach, kind="stable")]


def _evaluate(
    problem: AllocationProblem, routes: list[Route], order: list[int]
) -> tuple[list[Route], Schedule] | None:
    """Every route's tasks visited in `order`; None when an agent then runs over its battery."""
    rank = {task: n for n, task in enumerate(order)}
    s, u = problem.start, problem.terminal
    ordered = [(k, [s, *sorted(path[1:-1], key=rank.__getitem__), u]) for k, path in routes]
    limit = problem.energy_limit * (1 + TOL) + TOL
    if problem.energy_model == "agent" and any(route_energy(problem, k, p) > limit[k] for k, p in ordered):
        return None
    try:
        return ordered, schedule(problem, ordered)
    except ValueError:
        return None
