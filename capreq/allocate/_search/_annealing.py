"""A fast plan without a solver: greedy insertion of minimal valid teams, then annealing on the order."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from capreq.allocate._plans import Route, Schedule, schedule
from capreq.allocate._problem import TOL, AllocationProblem
from capreq.allocate._search._greedy import Greedy
from capreq.allocate._teams import Preprocessed

EVALUATIONS_PER_TASK = 150  # annealing moves per task (20 tasks: 3000 greedy plans, a few seconds)
ANNEAL_START = 0.01  # starting temperature, a share of the best seed plan's cost


@dataclass
class HeuristicPlan:
    """Routes and their earliest schedule."""

    routes: list[Route]
    plan: Schedule
    evaluations: int


def heuristic_plan(
    problem: AllocationProblem,
    pre: Preprocessed,
    seconds: float = 10.0,
    rng: np.random.Generator | None = None,
    max_evaluations: int | None = None,
) -> HeuristicPlan | None:
    """Greedy over several task orders, then simulated annealing on the order.

    A plain descent (accept only improvements) stalls within a few hundred moves; annealing from
    the best seed order, at a temperature of ANNEAL_START of its cost cooling linearly to zero, found
    plans 6-10 % cheaper at 20 tasks. The search makes max_evaluations moves (default
    EVALUATIONS_PER_TASK per task), so the same seed gives the same plan; `seconds` is only a guard
    for overloaded machines (when it trips, the plan can depend on the machine's speed).
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    deadline = time.perf_counter() + seconds
    cap = max_evaluations if max_evaluations is not None else EVALUATIONS_PER_TASK * problem.n_tasks
    evaluations = 0
    best: tuple[float, list[int], list[Route], Schedule] | None = None

    greedy = Greedy(problem, pre)

    def cost(order: list[int]) -> tuple[float, list[Route], Schedule] | None:
        nonlocal evaluations
        evaluations += 1
        routes = greedy.plan(order)
        if routes is None:
            return None
        plan = schedule(problem, routes)
        return plan.objective, routes, plan

    for order in _seed_orders(problem, pre):
        found = cost(order)
        if found is not None and (best is None or found[0] < best[0] - TOL):
            best = (found[0], list(order), found[1], found[2])
    swept = _swept(problem, pre)  # the sweep algorithm: a plan where tight batteries defeat the greedy
    if swept is not None and (best is None or swept[0] < best[0] - TOL):
        best = swept
    current, current_cost = (best[1], best[0]) if best is not None else (None, np.inf)
    start, moves = ANNEAL_START * abs(current_cost) if best is not None else 0.0, 0
    while moves < cap and time.perf_counter() < deadline:
        moves += 1
        if current is None:  # no seed order gave a plan (batteries run out): random orders until one does
            order = [int(i) for i in rng.permutation(problem.n_tasks)]
            found = cost(order)
            if found is not None:
                best = (found[0], order, found[1], found[2])
                current, current_cost, start = order, found[0], ANNEAL_START * abs(found[0])
            continue
        if problem.n_tasks < 2:
            break
        heat = start * (1.0 - moves / cap)
        order = neighbour_order(current, rng)
        found = cost(order)
        if found is None:
            continue
        worse = found[0] - current_cost
        if worse < 0 or (heat > 0 and rng.random() < np.exp(-worse / heat)):
            current, current_cost = order, found[0]
            if best is None or found[0] < best[0] - TOL:  # best is set once current is
                best = (found[0], list(order), found[1], found[2])
    if best is None:
        return None
    return HeuristicPlan(best[2], best[3], evaluations)


def _seed_orders(problem: AllocationProblem, pre: Preprocessed) -> list[list[int]]:
    """Task orders to start from: by distance from the depot, by task length, and by index."""
    s, u = problem.start, problem.terminal
    tasks = np.arange(problem.n_tasks)
    reach = np.where(pre.reach, pre.time_sp[:, s, : problem.n_tasks], np.inf).min(axis=0)
    back = np.where(pre.reach, pre.time_sp[:, : problem.n_tasks, u], np.inf).min(axis=0)
    length = np.where(pre.reach, problem.task_time, 0).max(axis=0)
    keys = [reach, -reach, -(reach + length + back), back - reach, -length, tasks]
    bearing = _bearing(problem)
    keys += [bearing, -bearing]  # the sweep algorithm's order: around the depot, both ways
    return [list(np.argsort(key, kind="stable")) for key in keys]


def _swept(
    problem: AllocationProblem, pre: Preprocessed
) -> tuple[float, list[int], list[Route], Schedule] | None:
    """The balanced greedy (`Greedy(balanced=True)`) around the depot both ways: the better plan."""
    balanced, bearing, best = Greedy(problem, pre, balanced=True), _bearing(problem), None
    for key in (bearing, -bearing):
        order = [int(i) for i in np.argsort(key, kind="stable")]
        routes = balanced.plan(order)
        if routes is not None:
            plan = schedule(problem, routes)
            if best is None or plan.objective < best[0] - TOL:
                best = (plan.objective, order, routes, plan)
    return best


def _bearing(problem: AllocationProblem) -> np.ndarray:
    """(M,) each task's angle around the depot in a plane fitted to the travel times.

    Classical multidimensional scaling of the least travel time over the types (the depot s and the
    tasks) gives places up to a rotation; with Euclidean legs they are the tasks' own places.
    """
    m, s = problem.n_tasks, problem.start
    nodes = [*range(m), s]
    legs = problem.travel_time.min(axis=0)[np.ix_(nodes, nodes)]
    sq = (0.5 * (legs + legs.T)) ** 2
    centre = np.eye(m + 1) - 1.0 / (m + 1)
    values, vectors = np.linalg.eigh(-0.5 * centre @ sq @ centre)
    plane = vectors[:, -2:] * np.sqrt(np.maximum(values[-2:], 0.0))
    rel = plane[:m] - plane[m]
    return np.round(np.arctan2(rel[:, 1], rel[:, 0]), 9)  # rounded: ties break by index on every machine


def neighbour_order(order: list[int], rng: np.random.Generator) -> list[int]:
    """Swap two tasks or move one task elsewhere in the order."""
    order = list(order)
    if len(order) < 2:
        return order
    i, j = rng.choice(len(order), size=2, replace=False)
    if rng.random() < 0.5:
        order[i], order[j] = order[j], order[i]
    else:
        order.insert(j, order.pop(i))
    return order
