"""A plan-level large-neighbourhood search: ruin and recreate over the tasks, keeping teams in sync.

Each step removes a few related tasks from every route that visits them, then reinserts them one by
one at their cheapest place, and accepts the result by simulated annealing on
C_d * energy + C_t * makespan. Two engines share that loop:

- solo (every minimal team is one agent, as in TSP and vehicle routing): a seed task and its nearest
  neighbours are removed; no agent ever waits, so a route's energy and duration are sums over its
  legs and an insertion is priced in O(1) from them; a 2-opt and or-opt descent polishes each new
  best plan.
- team (synchronised teams, `capreq.allocate._search._team`): tasks related by place, start time,
  shared agents or one agent's stretch are removed; a task goes back with the minimal team and the
  members' places that price cheapest at a common start, and the cheapest few are scheduled exactly
  (earliest starts, waiting for the last team member), so a precedence cycle is rejected.

The number of steps is fixed by the instance size and seed, so the same seed gives the same plan;
the deadline only guards overloaded machines.
"""

from __future__ import annotations

import math
import time

import numpy as np

from capreq.allocate._plans import Route, Schedule, schedule
from capreq.allocate._problem import TOL, AllocationProblem
from capreq.allocate._search._engine import Engine, Tours
from capreq.allocate._search._team import Team
from capreq.allocate._teams import Preprocessed

STEPS_PER_TASK = 400  # ruin-and-recreate steps per task (50 tasks: 20,000 steps)
TEAM_STEPS_PER_TASK = 40  # the team engine schedules a few candidates per task exactly, so it takes fewer
TEMPERATURE = 0.005  # starting temperature, a share of the start plan's cost, cooling to zero


def improve(
    problem: AllocationProblem,
    pre: Preprocessed,
    routes: list[Route],
    deadline: float,
    rng: np.random.Generator,
    steps: int | None = None,
) -> tuple[list[Route], Schedule] | None:
    """A plan at least as good as `routes` (None when `routes` cannot be improved on or is empty)."""
    types = [k for k, n in enumerate(problem.fleet) for _ in range(int(n))]
    solo = solo_types(problem, pre)
    if problem.n_tasks < 2 or (not routes and solo is None):
        return None
    engine: Engine = (_Solo if solo is not None else Team)(problem, pre, types, solo)
    tours = engine.assign(routes)
    if tours is None:
        return None
    built = not routes  # no plan to start from (tight batteries): insert every task into empty tours
    if built and not engine.recreate(tours, [int(i) for i in np.flatnonzero(problem.needs_team())], rng):
        return None
    per = STEPS_PER_TASK if solo is not None else TEAM_STEPS_PER_TASK
    best = _search(engine, tours, steps if steps is not None else per * problem.n_tasks, deadline, rng)
    best = tours if best is None and built else best
    if best is None:
        return None
    out = [(types[a], [problem.start, *tour, problem.terminal]) for a, tour in enumerate(best) if tour]
    return out, schedule(problem, out)


def solo_types(problem: AllocationProblem, pre: Preprocessed) -> list[set[int]] | None:
    """Per task the types one agent of which serves it alone, if every minimal team is one agent."""
    needs = problem.needs_team()
    out: list[set[int]] = []
    for i in range(problem.n_tasks):
        teams = pre.teams[i]
        if not needs[i]:
            out.append(set())
            continue
        if not pre.team_set or len(teams) == 0 or np.any(teams.sum(axis=1) != 1):
            return None
        out.append({int(np.argmax(t)) for t in teams})
    return out


def _search(
    engine: Engine, tours: Tours, steps: int, deadline: float, rng: np.random.Generator
) -> Tours | None:
    """Simulated annealing over ruin-and-recreate steps; the best plan seen, if it beats the start."""
    cost = engine.cost(tours)
    if cost is None:
        return None
    start_cost = best_cost = cost
    best = current = [list(t) for t in tours]
    heat0 = TEMPERATURE * abs(cost)
    tasks = engine.served(tours)
    for step in range(steps):
        if time.perf_counter() > deadline or len(tasks) < 2:
            break
        heat = heat0 * (1.0 - step / steps)
        trial = [list(t) for t in current]
        removed = engine.ruin(trial, tasks, rng)
        if not engine.recreate(trial, removed, rng):
            continue
        value = engine.cost(trial)
        if value is None:
            continue
        if value < cost - TOL or (heat > 0 and rng.random() < math.exp(-(value - cost) / heat)):
            current, cost = trial, value
            if value < best_cost - TOL * max(1.0, abs(best_cost)):
                current = engine.polish(current, deadline)
                cost = engine.cost(current) or value
                best, best_cost = [list(t) for t in current], cost
    return best if best_cost < start_cost - TOL * max(1.0, abs(start_cost)) else None


class _Solo(Engine):
    """One agent per task: routes are independent, their energy and duration additive over legs."""

    def __init__(
        self, problem: AllocationProblem, pre: Preprocessed, types: list[int], solo: list[set[int]] | None
    ) -> None:
        """The shared tables, and per type whether task-to-task legs are symmetric (for 2-opt)."""
        super().__init__(problem, pre, types, solo)
        m = problem.n_tasks
        self.symmetric = [
            bool(np.allclose(e[:m, :m], e[:m, :m].T) and np.allclose(t[:m, :m], t[:m, :m].T))
            for e, t in zip(problem.travel_energy, problem.travel_time, strict=True)
        ]

    def leg(self, k: int, a: int, b: int) -> tuple[float, float]:
        """Energy and time of going a -> b and serving b (if b is a task)."""
        t = self.travel[k][a][b] + (self.stay[k][b] if b != self.u else 0.0)
        return self.spend[k][a][b], t

    def totals(self, a: int, tour: list[int]) -> tuple[float, float]:
        """Energy and duration of agent a's tour."""
        k, energy, duration, here = self.types[a], 0.0, 0.0, self.s
        for nxt in [*tour, self.u]:
            e, t = self.leg(k, here, nxt)
            energy, duration, here = energy + e, duration + t, nxt
        return (energy, duration) if tour else (0.0, 0.0)

    def cost(self, tours: Tours) -> float | None:
        """C_d * energy + C_t * makespan, None when a tour breaks a battery or the deadline."""
        energy, makespan = 0.0, 0.0
        for a, tour in enumerate(tours):
            e, t = self.totals(a, tour)
            if e > self.limit[self.types[a]] or t > self.horizon:
                return None
            energy, makespan = energy + e, max(makespan, t)
        return self.cd * energy + self.ct * makespan

    def recreate(self, tours: Tours, removed: list[int], rng: np.random.Generator) -> bool:
        """Insert each removed task where C_d * energy + C_t * makespan grows least."""
        sums = [self.totals(a, t) for a, t in enumerate(tours)]
        order = list(removed)
        rng.shuffle(order)
        for task in order:
            ranked = sorted(range(len(tours)), key=lambda a: -sums[a][1])
            top, second = ranked[0], (ranked[1] if len(ranked) > 1 else None)
            best = None
            for a, tour in enumerate(tours):
                k = self.types[a]
                if k not in self.solo[task]:  # type: ignore[index]  # solo engines have the sets
                    continue
                others = sums[second][1] if a == top and second is not None else sums[top][1]
                if a == top and second is None:
                    others = 0.0
                e0, t0 = sums[a]
                nodes = [self.s, *tour, self.u]
                for p in range(len(nodes) - 1):
                    x, y = nodes[p], nodes[p + 1]
                    ex, tx = self.leg(k, x, task)
                    ey, ty = self.leg(k, task, y)
                    exy, txy = self.leg(k, x, y) if tour else (0.0, 0.0)
                    e, t = e0 + ex + ey - exy, t0 + tx + ty - txy
                    if e > self.limit[k] or t > self.horizon:
                        continue
                    score = self.cd * (e - e0) + self.ct * max(others, t)
                    if best is None or score < best[0]:
                        best = (score, a, p, e, t)
            if best is None:
                return False
            _, a, p, e, t = best
            tours[a].insert(p, task)
            sums[a] = (e, t)
        return True

    def polish(self, tours: Tours, deadline: float) -> Tours:
        """2-opt (symmetric legs) and or-opt (segments of 1-3 tasks) in each tour until neither helps.

        Each move is priced in O(1) from the legs it adds and removes (task times do not change).
        """
        for a in range(len(tours)):
            improved = True
            while improved and len(tours[a]) > 2 and time.perf_counter() < deadline:
                improved = self._two_opt(a, tours) or self._or_opt(a, tours)
        return tours

    def _fits(self, k: int, energy: float, duration: float) -> bool:
        """Within the battery and the deadline?"""
        return energy <= self.limit[k] and duration <= self.horizon

    def _two_opt(self, a: int, tours: Tours) -> bool:
        """Apply the first improving reversal of tours[a] (symmetric task-to-task legs only)."""
        k = self.types[a]
        if not self.symmetric[k]:
            return False
        e, t, cd, ct = self.spend[k], self.travel[k], self.cd, self.ct
        nodes = [self.s, *tours[a], self.u]
        energy, duration = self.totals(a, tours[a])
        n = len(tours[a])
        for i in range(1, n):
            a0, a1 = nodes[i - 1], nodes[i]
            for j in range(i + 1, n + 1):
                b0, b1 = nodes[j], nodes[j + 1]
                de = e[a0][b0] + e[a1][b1] - e[a0][a1] - e[b0][b1]
                dt = t[a0][b0] + t[a1][b1] - t[a0][a1] - t[b0][b1]
                if cd * de + ct * dt < -1e-9 and self._fits(k, energy + de, duration + dt):
                    tours[a] = nodes[1:i] + nodes[i : j + 1][::-1] + nodes[j + 1 : -1]
                    return True
        return False

    def _or_opt(self, a: int, tours: Tours) -> bool:
        """Apply the first improving move of a segment of 1-3 tasks elsewhere in tours[a]."""
        k = self.types[a]
        e, t, cd, ct = self.spend[k], self.travel[k], self.cd, self.ct
        nodes = [self.s, *tours[a], self.u]
        energy, duration = self.totals(a, tours[a])
        n = len(tours[a])
        for length in (1, 2, 3):
            for i in range(1, n - length + 2):
                first, last = nodes[i], nodes[i + length - 1]
                prev, nxt = nodes[i - 1], nodes[i + length]
                de0 = e[prev][nxt] - e[prev][first] - e[last][nxt]
                dt0 = t[prev][nxt] - t[prev][first] - t[last][nxt]
                for p in [*range(0, i - 1), *range(i + length, n + 1)]:
                    x, y = nodes[p], nodes[p + 1]
                    de = de0 + e[x][first] + e[last][y] - e[x][y]
                    dt = dt0 + t[x][first] + t[last][y] - t[x][y]
                    if cd * de + ct * dt < -1e-9 and self._fits(k, energy + de, duration + dt):
                        seg, rest = nodes[i : i + length], nodes[:i] + nodes[i + length :]
                        at = p + 1 if p < i else p + 1 - length
                        tours[a] = (rest[:at] + seg + rest[at:])[1:-1]
                        return True
        return False
