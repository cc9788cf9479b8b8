"""Candidate teams per task, the per-task feasibility check that names a shortfall, and route bounds."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from capreq.allocate._problem import TOL, AllocationProblem
from capreq.allocate._pulp import import_pulp
from capreq.allocate._solvers import cbc_command
from capreq.errors import DataError, InfeasibleError

MAX_ENUMERATED = 200_000  # team vectors per task beyond which the team-set layer is skipped


@dataclass
class Preprocessed:
    """Everything the models and the heuristic derive from a problem before solving."""

    reach: np.ndarray  # (K, M) bool: an agent of type k can go s -> i -> u within its energy
    teams: list[np.ndarray]  # per task: (n_i, K) valid teams (all minimal ones when team_set)
    team_set: bool  # teams lists every minimal valid team (so y can be written over them)
    team_ub: np.ndarray  # (K, M) int: most agents of type k a task ever needs
    exact_minimal: bool  # minimal teams suffice (triangle inequality, A >= 0)
    upward_closed: bool  # A >= 0: adding agents keeps a team valid
    energy_sp: np.ndarray  # (K, N, N) shortest energy paths
    time_sp: np.ndarray  # (K, N, N) shortest travel-time paths
    chain_floors: dict[tuple[bytes, bytes], float] = field(default_factory=dict)  # by (earliest, tail)


def preprocess(problem: AllocationProblem) -> Preprocessed:
    """Reachability, candidate teams and bounds; raises InfeasibleError naming an unservable task."""
    energy_sp = _shortest(problem.travel_energy)
    time_sp = _shortest(problem.travel_time)
    s, u = problem.start, problem.terminal
    tasks = np.arange(problem.n_tasks)
    reach = energy_sp[:, s, tasks] + energy_sp[:, tasks, u] <= problem.energy_limit[:, None] * (1 + TOL)
    reach &= problem.fleet[:, None] > 0
    upward = bool(np.all(problem.capabilities >= -TOL))
    triangle = _triangle(problem.travel_time, problem.task_time) and _triangle(problem.travel_energy, None)
    exact_minimal = upward and triangle
    caps = _per_type_cap(problem, reach)
    listed = _enumerate_minimal(problem, caps) if upward else None
    team_set = listed is not None
    if problem.team_filter is not None and not team_set:
        raise DataError("a team policy needs every minimal team listed: the team space is too large to list")
    teams = listed if listed is not None else [_smallest_team(problem, caps[:, i], int(i)) for i in tasks]
    for i in tasks:
        if len(teams[i]) == 0:
            _raise_unservable(problem, int(i), caps[:, i], reach[:, i])
    if team_set and exact_minimal:
        team_ub = np.stack(
            [t.max(axis=0) if len(t) else np.zeros(problem.n_types, int) for t in teams], axis=1
        )
    else:
        team_ub = caps.copy()
    return Preprocessed(
        reach, teams, team_set, team_ub.astype(np.int64), exact_minimal, upward, energy_sp, time_sp
    )


def _per_type_cap(problem: AllocationProblem, reach: np.ndarray) -> np.ndarray:
    """(K, M) most agents of type k any team at task i may hold (fleet, size cap, energy reach)."""
    cap = np.repeat(problem.fleet[:, None], problem.n_tasks, axis=1)
    if problem.max_team_size is not None:
        cap = np.minimum(cap, int(problem.max_team_size))
    return np.where(reach, cap, 0)


def _enumerate_minimal(problem: AllocationProblem, caps: np.ndarray) -> list[np.ndarray] | None:
    """Per task the minimal valid teams (no valid proper sub-team); None when too many to list."""
    out = []
    for i in range(problem.n_tasks):
        limits = caps[:, i]
        total = int(np.prod(limits + 1, dtype=float)) if len(limits) else 1
        if total > MAX_ENUMERATED:
            return None
        grid = np.array(list(itertools.product(*[range(int(n) + 1) for n in limits])), dtype=np.int64)
        grid = grid.reshape(-1, problem.n_types)
        if problem.max_team_size is not None:
            grid = grid[grid.sum(axis=1) <= problem.max_team_size]
        ok = problem.meets(grid, i)
        if problem.team_filter is not None:  # a team policy (capreq.allocate.TeamPolicy)
            ok &= np.asarray(problem.team_filter(grid, i), dtype=bool)
        valid = grid[ok]
        out.append(_minimal_rows(valid))
    return out


def _smallest_team(problem: AllocationProblem, cap: np.ndarray, task: int) -> np.ndarray:
    """(0 or 1, K): a smallest valid team for one task by a tiny MILP (when teams are too many to list)."""
    pulp = import_pulp()
    lp = pulp.LpProblem(f"team_{task}", pulp.LpMinimize)
    y = [lp.add_variable(f"y_{k}", 0, int(cap[k]), cat="Integer") for k in range(problem.n_types)]
    lp += pulp.lpSum(y)
    have = problem.capability_terms(lp, y, np.asarray(cap, dtype=np.int64), "team")
    for c in range(problem.capabilities.shape[0]):
        lp += have[c] >= problem.requirements[c, task] - problem.tol, f"req_{c}"
    if problem.max_team_size is not None:
        lp += pulp.lpSum(y) <= problem.max_team_size, "size_cap"
    lp.solve(cbc_command(msg=False, timeLimit=10))
    if pulp.LpStatus[lp.status] != "Optimal":
        return np.zeros((0, problem.n_types), dtype=np.int64)
    return np.array([[round(v.value() or 0) for v in y]], dtype=np.int64)


def _minimal_rows(valid: np.ndarray) -> np.ndarray:
    """Rows with no other row <= them component-wise (and different)."""
    if len(valid) == 0:
        return valid
    order = np.argsort(valid.sum(axis=1), kind="stable")
    kept: list[np.ndarray] = []
    for row in valid[order]:
        if not any(np.all(k <= row) for k in kept):
            kept.append(row)
    return np.array(kept, dtype=np.int64)


def _raise_unservable(problem: AllocationProblem, task: int, cap: np.ndarray, reach: np.ndarray) -> None:
    """Name the capability a task falls short on (or the energy/fleet limit behind it)."""
    name = problem.task_name(task)
    limit = f"size cap {problem.max_team_size}" if problem.max_team_size else "no size cap"
    shortfalls = []
    for c in range(problem.capabilities.shape[0]):
        need = problem.requirements[c, task]
        if need <= problem.tol:
            continue
        best = _best_single(problem, c, cap, problem.max_team_size)
        if best < need - problem.tol:
            shortfalls.append(f"{problem.capability_name(c)} (needs {need:g}, best team reaches {best:g})")
    unreachable = [
        problem.type_name(k) for k in range(problem.n_types) if problem.fleet[k] > 0 and not reach[k]
    ]
    why = f"; types that cannot reach it within their energy limit: {unreachable}" if unreachable else ""
    if shortfalls:
        raise InfeasibleError(
            f"task {name!r}: no team within the fleet and {limit} can serve it; "
            f"it falls short on {', '.join(shortfalls)}{why}"
        )
    raise InfeasibleError(
        f"task {name!r}: no team within the fleet and {limit} meets all its "
        f"requirements at once (each capability alone is reachable){why}"
    )


def _best_single(problem: AllocationProblem, c: int, cap: np.ndarray, size: int | None) -> float:
    """Most of capability c a team within per-type caps and the size cap can hold (greedy, exact).

    Agents are taken by what each next one adds; with non-increasing level weights (a cumulative
    model has equal ones) the greedy choice is optimal.
    """
    room = np.inf if size is None else size
    taken = np.zeros(problem.n_types, dtype=np.int64)
    total = 0.0
    while room > 0:
        gains = [
            problem.level_weight(c, k, int(taken[k]) + 1) if taken[k] < cap[k] else 0.0
            for k in range(problem.n_types)
        ]
        k = int(np.argmax(gains))
        if gains[k] <= 0:
            break
        total += gains[k]
        taken[k] += 1
        room -= 1
    return total


def _shortest(weights: np.ndarray) -> np.ndarray:
    """All-pairs shortest paths per type (Floyd-Warshall, vectorised over the intermediate node)."""
    dist = weights.copy()
    for via in range(dist.shape[1]):
        dist = np.minimum(dist, dist[:, :, via : via + 1] + dist[:, via : via + 1, :])
    return dist


def _triangle(weights: np.ndarray, stay: np.ndarray | None) -> bool:
    """Does going i -> l -> j (staying at l if l is a task) never beat i -> j?"""
    n_tasks = weights.shape[1] - 2
    extra = np.zeros(weights.shape[:2])
    if stay is not None:
        extra[:, :n_tasks] = stay
    via = weights[:, :, :, None] + extra[:, None, :, None] + weights[:, None, :, :]  # k, i, l, j
    best = via.min(axis=2)
    return bool(np.all(weights <= best + TOL * (1 + np.abs(best))))
