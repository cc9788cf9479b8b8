"""Root cutting planes: generalized subtour cuts separated by max-flow on the LP's agent flows.

Every agent starts at s, so for any set S of tasks (s not in S) the type-k agents that ever enter S
number at least the team size y_ki of each task i in S:  sum_{a not in S, b in S} x_kab >= y_ki.
The LP relaxation violates this with circulations between tasks (agents that never left the depot);
a minimum s-i cut in the graph with capacities x_k finds the most violated S exactly.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from capreq.allocate._exact._model import Milp
from capreq.allocate._problem import AllocationProblem
from capreq.allocate._pulp import import_pulp
from capreq.allocate._solvers import highs_threads, quiet_banner

VIOLATION = 1e-3


@dataclass(frozen=True)
class CutRounds:
    """What the root cut loop did."""

    added: int  # cuts added to the model
    rounds: int  # LPs solved
    root_lp_bound: float  # the last optimal LP's objective (NaN when none was optimal)


def add_subtour_cuts(
    problem: AllocationProblem, m: Milp, threads: int, seconds: float, rounds: int = 30
) -> CutRounds:
    """Solve the LP, add every violated cut, repeat; returns counts and the last LP bound."""
    pulp = import_pulp()
    deadline = time.perf_counter() + seconds
    added, bound, done = 0, float("nan"), 0
    lp_solver = pulp.HiGHS(msg=False, mip=False, threads=highs_threads(threads))
    for done in range(1, rounds + 1):  # noqa: B007 - `done` is reported
        with quiet_banner():
            m.lp.solve(lp_solver)
        if pulp.LpStatus[m.lp.status] != "Optimal":
            break
        bound = float(pulp.value(m.lp.objective))
        new = _separate(problem, m, added)
        added += new
        if new == 0 or time.perf_counter() > deadline:
            break
    for var in m.lp.variables():  # the LP values must not pose as a MIP start
        var.varValue = None
    return CutRounds(added, done, bound)


def _separate(problem: AllocationProblem, m: Milp, offset: int) -> int:
    """Add the cut of every (type, task) whose min s-task cut is below its team size."""
    pulp = import_pulp()
    s, u, n_nodes = problem.start, problem.terminal, problem.n_tasks + 2
    count = 0
    for k in range(problem.n_types):
        cap = np.zeros((n_nodes, n_nodes))
        for (kk, a, b), x in m.x.items():
            if kk == k:
                cap[a, b] = max(0.0, x.varValue or 0.0)
        seen: set[tuple] = set()
        for i in range(problem.n_tasks):
            need = m.y[k, i].varValue or 0.0
            if need <= VIOLATION:
                continue
            for into in (True, False):
                value, side = _min_cut(cap, s, i) if into else _min_cut(cap, i, u)
                if value >= need - VIOLATION:
                    continue
                if into:
                    tasks = frozenset(n for n in side if n < problem.n_tasks)
                else:
                    tasks = frozenset(n for n in range(problem.n_tasks) if n not in side)
                key = (into, i, tasks)
                if key in seen:
                    continue
                seen.add(key)
                crossing = [
                    x
                    for (kk, a, b), x in m.x.items()
                    if kk == k
                    and ((b in tasks and a not in tasks) if into else (a in tasks and b not in tasks))
                ]
                name = "subtour_in" if into else "subtour_out"
                m.lp += pulp.lpSum(crossing) >= m.y[k, i], f"{name}_{k}_{i}_{offset + count}"
                count += 1
    return count


def _min_cut(cap: np.ndarray, source: int, sink: int) -> tuple[float, set[int]]:
    """Max-flow value from source to sink and the sink side of a min cut (Edmonds-Karp, dense)."""
    residual = cap.copy()
    total = 0.0
    n = len(cap)
    while True:
        parent = np.full(n, -1)
        parent[source] = source
        queue = deque([source])
        while queue and parent[sink] < 0:
            node = queue.popleft()
            for nxt in np.flatnonzero((residual[node] > 1e-9) & (parent < 0)):
                parent[nxt] = node
                queue.append(int(nxt))
        if parent[sink] < 0:
            reach = set(np.flatnonzero(parent >= 0).tolist())
            return total, set(range(n)) - reach
        push, node = np.inf, sink
        while node != source:
            push = min(push, residual[parent[node], node])
            node = parent[node]
        node = sink
        while node != source:
            residual[parent[node], node] -= push
            residual[node, parent[node]] += push
            node = parent[node]
        total += push
