"""A plan-level large-neighbourhood search: ruin and recreate over the tasks, keeping teams in sync.

Each step removes a few related tasks (a seed task and its nearest neighbours) from every route
that visits them, then reinserts them one by one at their cheapest place, and accepts the result by
simulated annealing on C_d * energy + C_t * makespan. Two engines share that loop:

- solo (every minimal team is one agent, as in TSP and vehicle routing): no agent ever waits, so a
  route's energy and duration are sums over its legs and an insertion is priced in O(1) from them;
  a 2-opt and or-opt descent polishes each new best plan.
- team (synchronised teams): a task goes back with one of its minimal teams, each member at the
  place in its route that adds least energy and arrival time, and every candidate plan is scheduled
  exactly (earliest starts, waiting for the last team member), so a precedence cycle is rejected.

The number of steps is fixed by the instance size and seed, so the same seed gives the same plan;
the deadline only guards overloaded machines.
"""

from __future__ import annotations

import math
import time

import numpy as np

from capreq.allocate._plans import Route, Schedule, schedule
from capreq.allocate._problem import TOL, AllocationProblem
from capreq.allocate._teams import Preprocessed

STEPS_PER_TASK = 400  # ruin-and-recreate steps per task (50 tasks: 20,000 steps)
TEAM_STEPS_PER_TASK = 20  # the team engine schedules every candidate, so it takes fewer
MAX_RUIN = 12  # most tasks removed in one step
TEMPERATURE = 0.005  # starting temperature, a share of the start plan's cost, cooling to zero

Tours = list[list[int]]  # per agent its tasks in order (no depots); agents in fleet order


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
    engine: _Engine = (_Solo if solo is not None else _Team)(problem, pre, types, solo)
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
    engine: _Engine, tours: Tours, steps: int, deadline: float, rng: np.random.Generator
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


class _Engine:
    """What the search needs of an engine."""

    def __init__(
        self, problem: AllocationProblem, pre: Preprocessed, types: list[int], solo: list[set[int]] | None
    ) -> None:
        """Tables as nested lists (numpy scalar indexing costs a microsecond each)."""
        self.problem, self.pre, self.types, self.solo = problem, pre, types, solo
        self.s, self.u = problem.start, problem.terminal
        self.travel = problem.travel_time.tolist()
        self.spend = problem.travel_energy.tolist()
        self.stay = problem.task_time.tolist()
        self.limit = [float(x) * (1 + TOL) + TOL for x in problem.energy_limit]
        self.cd, self.ct = problem.energy_weight, problem.time_weight
        self.horizon = problem.horizon_s * (1 + TOL) + TOL if problem.horizon_s is not None else math.inf
        closeness = pre.time_sp[:, : problem.n_tasks, : problem.n_tasks].min(axis=0)
        self.near = np.argsort(closeness, axis=1, kind="stable").tolist()

    def assign(self, routes: list[Route]) -> Tours | None:
        """Routes onto the fleet's agents (each agent of a type takes one route of that type)."""
        tours: Tours = [[] for _ in self.types]
        free = {k: [a for a, t in enumerate(self.types) if t == k] for k in set(self.types)}
        for k, path in routes:
            if not free.get(k):
                return None
            tours[free[k].pop(0)] = [n for n in path if n not in (self.s, self.u)]
        return tours

    def served(self, tours: Tours) -> list[int]:
        """The tasks the plan visits."""
        return sorted({i for tour in tours for i in tour})

    def ruin(self, tours: Tours, tasks: list[int], rng: np.random.Generator) -> list[int]:
        """Remove a seed task and its nearest served neighbours from every tour; return them."""
        size = int(rng.integers(1, min(MAX_RUIN, max(2, len(tasks) // 3)) + 1))
        seed = tasks[int(rng.integers(len(tasks)))]
        chosen = set(tasks)
        removed = [j for j in self.near[seed] if j in chosen][:size]
        gone = set(removed)
        for tour in tours:
            tour[:] = [i for i in tour if i not in gone]
        return removed

    def cost(self, tours: Tours) -> float | None:  # pragma: no cover - overridden
        raise NotImplementedError

    def recreate(
        self, tours: Tours, removed: list[int], rng: np.random.Generator
    ) -> bool:  # pragma: no cover
        raise NotImplementedError

    def polish(self, tours: Tours, deadline: float) -> Tours:
        """A local descent on a new best plan (none by default)."""
        return tours


class _Solo(_Engine):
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


class _Team(_Engine):
    """Synchronised teams: each candidate plan is scheduled exactly."""

    def cost(self, tours: Tours) -> float | None:
        """C_d * energy + C_t * makespan of the earliest schedule; None on a cycle, battery or deadline."""
        timed = self._times(tours)
        return None if timed is None else timed[0]

    def _times(self, tours: Tours) -> tuple[float, list[float]] | None:
        """The objective and task starts: each task starts when its last agent arrives."""
        n = self.problem.n_tasks
        need = [0] * n
        for tour in tours:
            for i in tour:
                need[i] += 1
        arrived, latest, start = [0] * n, [0.0] * n, [0.0] * n
        waiting: list[list[int]] = [[] for _ in range(n)]
        pos, ready, node = [0] * len(tours), [0.0] * len(tours), [self.s] * len(tours)
        stack, makespan, energy, done = list(range(len(tours))), 0.0, 0.0, 0
        while stack:
            a = stack.pop()
            tour, k = tours[a], self.types[a]
            if not tour:
                done += 1
                continue
            if pos[a] == len(tour):
                makespan = max(makespan, ready[a] + self.travel[k][node[a]][self.u])
                done += 1
                continue
            task = tour[pos[a]]
            latest[task] = max(latest[task], ready[a] + self.travel[k][node[a]][task])
            arrived[task] += 1
            waiting[task].append(a)
            if arrived[task] == need[task]:
                start[task] = latest[task]
                for b in waiting[task]:
                    ready[b] = start[task] + self.stay[self.types[b]][task]
                    node[b], pos[b] = task, pos[b] + 1
                    stack.append(b)
        if done < len(tours) or makespan > self.horizon:
            return None  # some agent waits on a task that waits on it: a precedence cycle
        for a, tour in enumerate(tours):
            k, here, e = self.types[a], self.s, 0.0
            for nxt in [*tour, self.u] if tour else []:
                e, here = e + self.spend[k][here][nxt], nxt
            if e > self.limit[k]:
                return None
            energy += e
        return self.cd * energy + self.ct * makespan, start

    def recreate(self, tours: Tours, removed: list[int], rng: np.random.Generator) -> bool:
        """Put each task back with the cheapest of its minimal teams (each member at its best place)."""
        order = list(removed)
        rng.shuffle(order)
        for task in order:
            timed = self._times(tours)
            if timed is None:
                return False
            starts = timed[1]
            best = None
            for team in self.pre.teams[task]:
                trial = self._place(tours, task, team, starts)
                if trial is None:
                    continue
                value = self.cost(trial)
                if value is not None and (best is None or value < best[0]):
                    best = (value, trial)
            if best is None:
                return False
            tours[:] = best[1]
        return True

    def _place(self, tours: Tours, task: int, team: np.ndarray, starts: list[float]) -> Tours | None:
        """The tours with `team`'s agents added at `task`, each at its cheapest place by a local price."""
        out = [list(t) for t in tours]
        for k, count in enumerate(team):
            options: list[tuple[float, int, int]] = []
            for a, tour in enumerate(out):
                if self.types[a] != k or task in tour:
                    continue
                place = self._best_place(a, tour, task, starts)
                if place is not None:
                    options.append(place)
            if len(options) < count:
                return None
            options.sort()
            for _, a, p in options[: int(count)]:
                out[a].insert(p, task)
        return out

    def _best_place(
        self, a: int, tour: list[int], task: int, starts: list[float]
    ) -> tuple[float, int, int] | None:
        """(price, agent, position): C_d * added energy + C_t * arrival time at the task."""
        k, best = self.types[a], None
        nodes = [self.s, *tour, self.u]
        for p in range(len(nodes) - 1):
            x, y = nodes[p], nodes[p + 1]
            added = self.spend[k][x][task] + self.spend[k][task][y] - (self.spend[k][x][y] if tour else 0.0)
            leave = 0.0 if x == self.s else starts[x] + self.stay[k][x]
            arrive = leave + self.travel[k][x][task]
            onward = arrive + self.stay[k][task] + self.travel[k][task][y]  # at y, if nobody waits here
            was = starts[y] if y != self.u else onward  # a later start of y delays y's whole team
            price = self.cd * added + self.ct * (arrive + 2.0 * max(0.0, onward - was))
            if best is None or price < best[0]:
                best = (price, a, p)
        return best
