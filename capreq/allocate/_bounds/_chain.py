"""The chain floor on the makespan: tasks that must share an agent are done one after another.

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
MAX_CHAINS = 2  # distinct cliques whose chain is solved (each a Held-Karp over up to 2^12 sets)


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


def chain_floor(
    problem: AllocationProblem, pre: Preprocessed, earliest: np.ndarray, tail: np.ndarray
) -> float:
    """Largest chain bound over greedy cliques of the conflict graph (0 when nothing conflicts)."""
    key = (earliest.tobytes(), tail.tobytes())  # make_bounds asks again for every window: solve once
    if key not in pre.chain_floors:
        pre.chain_floors[key] = _longest_chain(problem, pre, earliest, tail)
    return pre.chain_floors[key]


def _longest_chain(
    problem: AllocationProblem, pre: Preprocessed, earliest: np.ndarray, tail: np.ndarray
) -> float:
    """The chain bound itself."""
    clash = conflicts(problem, pre)
    if not clash.any():
        return 0.0
    gap = _least_steps(problem, pre)
    best, seen = 0.0, set[frozenset[int]]()
    for seed in np.flatnonzero(clash.any(axis=1)):
        clique = [int(seed)]
        for other in np.argsort(-problem.task_time.max(axis=0)):
            if other not in clique and all(clash[other, c] for c in clique) and len(clique) < MAX_CLIQUE:
                clique.append(int(other))
        key = frozenset(clique)
        if key not in seen and len(seen) < MAX_CHAINS:  # seeds of one clique give the same chain
            seen.add(key)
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
    bits = 1 << np.arange(size)
    for mask in range(1, full):  # masks grow, so every subset is final before its supersets
        here = cost[mask]
        if not np.isfinite(here).any():
            continue
        reach = (here[:, None] + step).min(axis=0)  # best arrival at each next task from this set
        nxt = np.flatnonzero((mask & bits) == 0)
        bigger = mask | bits[nxt]
        cost[bigger, nxt] = np.minimum(cost[bigger, nxt], reach[nxt])
    finish = cost[full - 1] + tail[idx]
    return float(finish.min())
