"""Route columns: every single-agent route that can appear in a plan better than the incumbent.

An agent's route s -> i1 -> ... -> iL -> u is feasible on its own when it fits the horizon (each task
no earlier than its earliest start, no later than its latest) and, in the per-agent energy model,
within one battery. Writing the arc flow x_k as a sum of such routes (x_kij = sum of lambda_r over
routes r of type k through (i, j)) removes what makes the arc relaxation weak: circulations between
tasks, fractional agents chaining more tasks than a horizon holds, and per-agent energy spread over a
type. Any plan decomposes into its agents' routes, so no plan within the horizon is cut off.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from capreq.allocate._exact import Milp
from capreq.allocate._problem import TOL, AllocationProblem
from capreq.allocate._pulp import import_pulp
from capreq.allocate._teams import Preprocessed

MAX_ROUTES = 60_000  # beyond this many routes the columns are skipped (the arc model stays valid)


@dataclass(frozen=True)
class RouteColumn:
    """One agent route of type `agent_type`: its tasks in order, energy and least duration."""

    agent_type: int
    tasks: tuple[int, ...]
    energy: float
    duration: float  # s -> u without waiting
    need: float  # the shortest makespan bound this route fits (its tasks' tails included)

    def path(self, problem: AllocationProblem) -> list[int]:
        """The route as nodes [s, tasks..., u]."""
        return [problem.start, *self.tasks, problem.terminal]


def enumerate_routes(
    problem: AllocationProblem,
    pre: Preprocessed,
    horizon: float,
    earliest: np.ndarray,
    tail: np.ndarray,
    allowed: list[set[tuple[int, int]]],
    limit: int = MAX_ROUTES,
) -> list[RouteColumn] | None:
    """All routes over allowed edges that start each task in [earliest, horizon - tail]; None past `limit`."""
    out: list[RouteColumn] = []
    for k in range(problem.n_types):
        if not _routes_of_type(problem, pre, k, horizon, earliest, tail, allowed[k], out, limit):
            return None
    return out


def _routes_of_type(
    problem: AllocationProblem,
    pre: Preprocessed,
    k: int,
    horizon: float,
    earliest: np.ndarray,
    tail: np.ndarray,
    allowed: set[tuple[int, int]],
    out: list[RouteColumn],
    limit: int,
) -> bool:
    """Depth-first extension of routes of type k; False once `limit` routes are exceeded."""
    s, u = problem.start, problem.terminal
    travel, energy, stay = problem.travel_time[k], problem.travel_energy[k], problem.task_time[k]
    budget = problem.energy_limit[k] * (1 + TOL) + TOL if problem.energy_model == "agent" else np.inf
    tasks = [i for i in range(problem.n_tasks) if pre.team_ub[k, i] > 0]
    horizon = horizon + TOL * (1 + horizon)

    def extend(path: list[int], start: float, spent: float, need: float) -> bool:
        last = path[-1]
        leave = start + stay[last]
        finish = leave + travel[last, u]
        if (last, u) in allowed and finish <= horizon and spent + energy[last, u] <= budget:
            out.append(
                RouteColumn(
                    k, tuple(path), float(spent + energy[last, u]), float(finish), float(max(need, finish))
                )
            )
            if len(out) > limit:
                return False
        for nxt in tasks:
            if nxt in path or (last, nxt) not in allowed:
                continue
            begin = max(leave + travel[last, nxt], earliest[nxt])
            used = spent + energy[last, nxt]
            if begin + tail[nxt] > horizon or used + pre.energy_sp[k, nxt, u] > budget:
                continue
            path.append(nxt)
            if not extend(path, begin, used, max(need, begin + tail[nxt])):
                return False
            path.pop()
        return True

    for first in tasks:
        if (s, first) not in allowed:
            continue
        begin = max(travel[s, first], earliest[first])
        fits = begin + tail[first] <= horizon and energy[s, first] + pre.energy_sp[k, first, u] <= budget
        if fits and not extend([first], begin, float(energy[s, first]), begin + tail[first]):
            return False
    return True


def dominant_orders(columns: list[RouteColumn]) -> list[RouteColumn]:
    """Per (type, task set) only the orders no other order beats on both energy and fit.

    Enough for the route relaxation, which ignores synchronisation; the exact windows keep every order.
    """
    groups: dict[tuple[int, frozenset[int]], list[RouteColumn]] = {}
    for column in columns:
        groups.setdefault((column.agent_type, frozenset(column.tasks)), []).append(column)
    kept = []
    for group in groups.values():
        best_need = np.inf
        for column in sorted(group, key=lambda c: (c.energy, c.need)):
            if column.need < best_need - TOL:
                kept.append(column)
                best_need = column.need
    return kept


def route_arcs(problem: AllocationProblem, column: RouteColumn) -> list[tuple[int, int]]:
    """The arcs s -> first, ..., last -> u of a route."""
    return list(itertools.pairwise(column.path(problem)))


def add_route_columns(
    problem: AllocationProblem,
    pre: Preprocessed,
    m: Milp,
    horizon: float,
    earliest: np.ndarray,
    tail: np.ndarray,
) -> bool:
    """Integer route columns with x_kij = sum of the routes through (i, j); False if too many to list."""
    pulp = import_pulp()
    allowed: list[set[tuple[int, int]]] = [set() for _ in range(problem.n_types)]
    for k, i, j in m.x:
        allowed[k].add((i, j))
    columns = enumerate_routes(problem, pre, horizon, earliest, tail, allowed)
    if columns is None:
        return False
    through: dict[tuple[int, int, int], list] = {}
    for n, column in enumerate(columns):
        most = int(min(pre.team_ub[column.agent_type, i] for i in column.tasks))
        var = m.lp.add_variable(f"route_{n}", 0, most, cat="Integer")
        m.columns.append((column, var))
        for a, b in route_arcs(problem, column):
            through.setdefault((column.agent_type, a, b), []).append(var)
    for key, x in m.x.items():
        m.lp += x == pulp.lpSum(through.get(key, [])), "routes_make_flow_{}_{}_{}".format(*key)
    return True
