"""Static lower bounds on the makespan: tasks that must share an agent are done one after another.

Two tasks conflict when every pair of their valid teams needs more agents of some type than the fleet
has: then one agent serves both, so their starts are at least (task time + travel) apart. Tasks of a
clique of the conflict graph run in a total order; the shortest such chain (Held-Karp over the order)
bounds t_u from below.
"""

from __future__ import annotations

import itertools

import numpy as np

from capreq.allocate._problem import AllocationProblem
from capreq.allocate._teams import Preprocessed

MAX_CLIQUE = 12


def conflicts(problem: AllocationProblem, pre: Preprocessed) -> np.ndarray:
    """(M, M) bool: tasks i and j cannot be served by disjoint agents."""
    n_tasks = problem.n_tasks
    out = np.zeros((n_tasks, n_tasks), dtype=bool)
    if not pre.team_set:
        return out
    needs = problem.needs_team()
    for i, j in itertools.combinations(range(n_tasks), 2):
        if needs[i] and needs[j]:
            over = pre.teams[i][:, None, :] + pre.teams[j][None, :, :] > problem.fleet
            out[i, j] = out[j, i] = bool(over.any(axis=-1).all())
    return out


def makespan_floor(
    problem: AllocationProblem, pre: Preprocessed, earliest: np.ndarray, tail: np.ndarray
) -> float:
    """Largest chain bound over greedy cliques of the conflict graph (0 when nothing conflicts)."""
    clash = conflicts(problem, pre)
    if not clash.any():
        return 0.0
    gap = _least_steps(problem, pre)
    best = 0.0
    for seed in np.flatnonzero(clash.any(axis=1)):
        clique = [int(seed)]
        for other in np.argsort(-problem.task_time.max(axis=0)):
            if other not in clique and all(clash[other, c] for c in clique) and len(clique) < MAX_CLIQUE:
                clique.append(int(other))
        best = max(best, _chain(clique, gap, earliest, tail))
    return best


def _least_steps(problem: AllocationProblem, pre: Preprocessed) -> np.ndarray:
    """(M, M) least t_j - t_i when an agent goes from task i to task j (over types serving both)."""
    n_tasks = problem.n_tasks
    steps = problem.task_time[:, :, None] + pre.time_sp[:, :n_tasks, :n_tasks]
    both = (pre.team_ub[:, :, None] > 0) & (pre.team_ub[:, None, :] > 0)
    return np.where(both, steps, np.inf).min(axis=0)


def _chain(clique: list[int], gap: np.ndarray, earliest: np.ndarray, tail: np.ndarray) -> float:
    """min over orders of earliest(first) + sum of steps + tail(last), by Held-Karp."""
    size = len(clique)
    idx = np.array(clique)
    step = gap[np.ix_(idx, idx)]
    full = 1 << size
    cost = np.full((full, size), np.inf)
    for a in range(size):
        cost[1 << a, a] = earliest[idx[a]]
    for mask in range(full):
        for last in range(size):
            here = cost[mask, last]
            if not np.isfinite(here):
                continue
            for nxt in range(size):
                if not mask & (1 << nxt):
                    bigger = mask | (1 << nxt)
                    value = here + step[last, nxt]
                    if value < cost[bigger, nxt]:
                        cost[bigger, nxt] = value
    finish = cost[full - 1] + tail[idx]
    return float(finish.min())
