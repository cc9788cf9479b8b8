"""A lower bound that is always there: visit-by-visit energy and work floors, in milliseconds.

Every leg of a route enters one node and leaves another, so a plan's energy is half the sum, over
every task visit, of the leg that enters it and the leg that leaves it, plus half of each route's first
and last legs. Each visit of task i by an agent of type k enters by at least the cheapest leg into i
and leaves by at least the cheapest leg out of it, and task i is visited by at least one of its
minimal valid teams. The same count over times (plus the time at the task) is the work the agents
do; no agent finishes before its own work, so the makespan is at least the work over the agents,
and at least each task's earliest start plus the least time from it to u.
"""

from __future__ import annotations

import numpy as np

from capreq.allocate._bounds._energy_floor import energy_floor
from capreq.allocate._bounds._horizon import make_bounds
from capreq.allocate._bounds._makespan import makespan_floor
from capreq.allocate._problem import AllocationProblem
from capreq.allocate._teams import Preprocessed


def floor_parts(problem: AllocationProblem, pre: Preprocessed) -> tuple[float, float]:
    """(least energy, least makespan) of any plan: finite, (0, 0) when no task needs a team.

    Both hold for every plan at once, so C_d * energy + C_t * makespan bounds the objective.
    """
    if not problem.needs_team().any():
        return 0.0, 0.0
    energy = max(_visit_floor(problem, pre, problem.travel_energy, None), energy_floor(problem, pre))
    work = _visit_floor(problem, pre, problem.travel_time, problem.task_time)
    chain = makespan_floor(problem, make_bounds(problem, pre, None))
    return float(energy), float(max(work / max(1, int(problem.fleet.sum())), chain))


def _visit_floor(
    problem: AllocationProblem, pre: Preprocessed, legs: np.ndarray, stay: np.ndarray | None
) -> float:
    """Sum over tasks of the cheapest minimal team's (in + out) / 2 per member, plus the depot halves."""
    m, s, u = problem.n_tasks, problem.start, problem.terminal
    masked = legs.astype(float).copy()
    idx = np.arange(m)
    masked[:, idx, idx] = np.inf  # no leg from a task to itself
    into = np.minimum(masked[:, :m, :m].min(axis=1), masked[:, s, :m])  # (K, M) cheapest leg into i
    out = np.minimum(masked[:, :m, :m].min(axis=2), masked[:, :m, u])  # (K, M) cheapest leg out of i
    per_visit = 0.5 * (into + out) + (stay if stay is not None else 0.0)
    per_visit = np.where(pre.reach, per_visit, np.inf)
    total, used = 0.0, np.flatnonzero(problem.needs_team())
    for i in used:
        teams = pre.teams[i] if pre.team_set else np.eye(problem.n_types, dtype=np.int64)
        cost = teams @ np.where(np.isfinite(per_visit[:, i]), per_visit[:, i], 0.0)
        reachable = (teams > 0) <= pre.reach[:, i][None, :]
        total += float(cost[reachable.all(axis=1)].min()) if reachable.all(axis=1).any() else 0.0
    depot = masked[:, s, used].min() + masked[:, used, u].min()  # some route leaves s and reaches u
    return total + 0.5 * float(depot)
