"""Team instances at fleet scale that mean something: feasible by construction, or infeasible by it.

`with_known_batteries` takes the tasks of `capreq.bench.allocate.random_instance` (same kinds, same places)
and builds a plan for them without any solver: tasks in the order of their angle around the depot,
each served by its cheapest minimal team (least energy per metre), each member the least-loaded
agent of its type. Every route follows that one global order, so the plan schedules (nobody waits
on an agent that waits on them). The batteries are then set to the known plan's longest route per
type plus a margin, so a plan exists and `check_plan` confirms it; its objective is an upper bound
the solver should beat.

`cut_deadline` takes the same instance and sets a deadline shorter than the task time one type's
agents must spend on the visits its tasks force (every minimal team holds that type), divided over
its agents, yet longer than any single task needs: no plan exists, and the solver should say so with
the type named.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from capreq.allocate import AllocationProblem, AllocationResult, check_plan
from capreq.status import SolverStatus

MARGIN = 0.1  # batteries: the known plan's longest route of the type, plus this share


def minimal_teams(problem: AllocationProblem, task: int) -> np.ndarray:
    """(n, K) the minimal valid teams of a task within the fleet and the team cap (by enumeration)."""
    cap = int(problem.max_team_size or int(problem.fleet.sum()))
    grid = np.array(list(itertools.product(*[range(min(int(n), cap) + 1) for n in problem.fleet])))
    grid = grid[grid.sum(axis=1) <= cap]
    valid = grid[[problem.team_valid(team, task) for team in grid]]  # the problem's own test of a team
    below = np.all(valid[:, None, :] <= valid[None, :, :], axis=-1)  # below[j, i]: team j <= team i
    np.fill_diagonal(below, False)  # rows are distinct, so <= and different is a proper sub-team
    return valid[~below.any(axis=0)].astype(np.int64).reshape(-1, problem.n_types)


def known_plan(problem: AllocationProblem) -> AllocationResult:
    """A plan built without a solver (see the module docstring), with its earliest schedule and cost."""
    s, u = problem.start, problem.terminal
    order = _angle_order(problem)
    per_m = problem.travel_energy[:, s, :].sum(axis=1)  # proportional to each type's energy per metre
    paths = [[[s] for _ in range(int(n))] for n in problem.fleet]
    spent = [np.zeros(int(n)) for n in problem.fleet]
    teams = np.zeros((problem.n_types, problem.n_tasks), dtype=np.int64)
    for i in order:
        options = minimal_teams(problem, i)
        team = options[np.argmin(options @ per_m)]
        teams[:, i] = team
        for k in map(int, np.flatnonzero(team)):
            for a in np.argsort(spent[k], kind="stable")[: int(team[k])]:
                here = paths[k][a][-1]
                spent[k][a] += problem.travel_energy[k, here, i]
                paths[k][a].append(int(i))
    routes = [(k, [*p, u]) for k in range(problem.n_types) for p in paths[k] if len(p) > 1]
    return _scheduled(problem, routes, teams, order)


def _angle_order(problem: AllocationProblem) -> list[int]:
    """Tasks by their bearing from the depot (from travel energy of type 0 and the triangle of places)."""
    s, m = problem.start, problem.n_tasks
    d = problem.travel_energy[0]
    # classical multidimensional scaling of the depot and the tasks: positions up to a rotation
    nodes = [*range(m), s]
    sq = d[np.ix_(nodes, nodes)] ** 2
    centre = np.eye(m + 1) - 1.0 / (m + 1)
    gram = -0.5 * centre @ sq @ centre
    values, vectors = np.linalg.eigh(gram)
    xy = vectors[:, -2:] * np.sqrt(np.maximum(values[-2:], 0.0))
    rel = xy[:m] - xy[m]
    return [int(i) for i in np.argsort(np.arctan2(rel[:, 1], rel[:, 0]), kind="stable")]


def _scheduled(
    problem: AllocationProblem, routes: list[tuple[int, list[int]]], teams: np.ndarray, order: list[int]
) -> AllocationResult:
    """The earliest schedule of routes that all follow one global task order."""
    u = problem.terminal
    clock = [0.0] * len(routes)
    at = [0] * len(routes)  # index of each route's current node
    starts = np.full(problem.n_tasks, np.nan)
    for i in order:
        members = [r for r, (_, path) in enumerate(routes) if i in path]
        arrive = [clock[r] + problem.travel_time[routes[r][0], routes[r][1][at[r]], i] for r in members]
        starts[i] = max(arrive, default=0.0)
        for r in members:
            k = routes[r][0]
            clock[r], at[r] = starts[i] + problem.task_time[k, i], routes[r][1].index(i)
    ends = [clock[r] + problem.travel_time[k, path[at[r]], u] for r, (k, path) in enumerate(routes)]
    energy = sum(
        float(problem.travel_energy[k, a, b]) for k, path in routes for a, b in itertools.pairwise(path)
    )
    makespan = max(ends, default=0.0)
    objective = problem.energy_weight * energy + problem.time_weight * makespan
    return AllocationResult(
        SolverStatus.FEASIBLE, objective, np.nan, np.nan, 0.0, teams, routes, starts, makespan, energy
    )


def route_energy(problem: AllocationProblem, k: int, path: list[int]) -> float:
    """Energy of one route of an agent of type k."""
    return float(sum(problem.travel_energy[k, a, b] for a, b in itertools.pairwise(path)))


def with_known_batteries(
    problem: AllocationProblem, margin: float = MARGIN
) -> tuple[AllocationProblem, AllocationResult]:
    """The problem with batteries from its known plan (+ margin), and that plan, checked."""
    plan = known_plan(problem)
    longest = np.zeros(problem.n_types)
    for k, path in plan.routes:
        longest[k] = max(longest[k], route_energy(problem, k, path))
    unused = longest == 0
    longest[unused] = longest.max()  # a type the known plan leaves out gets the largest battery
    limits = np.round((1.0 + margin) * longest, 1)
    fitted = _replace(problem, energy_limit=limits)
    violations = check_plan(fitted, plan)
    if violations:  # the construction is wrong, not the instance: say so loudly
        raise RuntimeError(f"known plan fails check_plan: {violations[:3]}")
    return fitted, plan


def cut_deadline(problem: AllocationProblem, share: float = 0.95) -> tuple[AllocationProblem, str] | None:
    """The problem with a deadline its forced work cannot keep, though every single task could.

    A type's agents spend at least the task times of the visits its tasks force (every minimal team
    holds that type), so n_k agents need at least that work / n_k seconds. The deadline is `share` of
    the largest such time over the types, and at least each task's own least time (depot, task,
    depot), so that no task alone rules the deadline out.

    Returns the infeasible problem and a sentence naming the type and its work, or None when a
    single task needs longer than that deadline (small instances force too little work).
    """
    m, s, u = problem.n_tasks, problem.start, problem.terminal
    forced = np.stack([minimal_teams(problem, i).min(axis=0) for i in range(m)], axis=1)  # (K, M)
    work = (forced * problem.task_time).sum(axis=1) / np.maximum(problem.fleet, 1)  # (K,) s per agent
    k = int(np.argmax(work))
    alone = problem.travel_time[:, s, :m] + problem.task_time + problem.travel_time[:, :m, u]
    single = max(float(alone[forced[:, i] > 0, i].max(initial=0.0)) for i in range(m))
    horizon = round(share * float(work[k]), 1)
    if horizon <= single:
        return None
    name = problem.type_name(k)
    why = (
        f"deadline {horizon:g} s: the tasks that force {name} hold {int(forced[k].sum())} of its visits, "
        f"{float(work[k]):.1f} s of task time for each of its {int(problem.fleet[k])} agents"
    )
    return _replace(problem, horizon_s=horizon), why


def _replace(problem: AllocationProblem, **changes: object) -> AllocationProblem:
    """A copy of the problem with some fields changed (validated again)."""
    return dataclasses.replace(problem, **changes)  # type: ignore[arg-type]
