"""The team engine of the plan-level search: synchronised teams, every candidate scheduled exactly.

A task starts when the last member of its team arrives, so a route's cost is no sum over its legs.
Each candidate plan is scheduled by a pass over the agents (earliest starts, waiting for the last
member); a plan in which two agents would wait on each other is rejected as a precedence cycle.
"""

from __future__ import annotations

import numpy as np

from capreq.allocate._problem import AllocationProblem
from capreq.allocate._search._engine import Engine, Tours
from capreq.allocate._teams import Preprocessed

TRIES = 3  # member choices per task scheduled exactly (the cheapest by their price)
STARTS = 8  # common starts tried per team
# how a step picks the tasks it removes: a seed task and its nearest tasks; the tasks whose starts
# are closest to the seed's (they compete for the same agents at the same time); the nearest of the
# tasks the seed's agents also serve; a stretch of one agent's tour
RUINS = ("near", "time", "agents", "run")

Option = tuple[float, float, float, int, int]  # added energy, arrival, time to the end, agent, place


class Timeline:
    """The earliest schedule of a set of tours: objective, task starts, the order starts were fixed."""

    __slots__ = ("energy", "makespan", "objective", "order", "start")

    def __init__(
        self, objective: float, start: list[float], order: list[int], energy: list[float], makespan: float
    ) -> None:
        """Per task its start; `order` is a topological order of the served tasks; energy per agent."""
        self.objective, self.start, self.order = objective, start, order
        self.energy, self.makespan = energy, makespan


class Team(Engine):
    """Synchronised teams: ruin by place, time or shared agents; insert a whole team at once."""

    def __init__(
        self, problem: AllocationProblem, pre: Preprocessed, types: list[int], solo: list[set[int]] | None
    ) -> None:
        """The shared tables, and per task the size of its smallest minimal team."""
        super().__init__(problem, pre, types, solo)
        self.team_size = [int(t.sum(axis=1).min()) if len(t) else 0 for t in pre.teams]

    def cost(self, tours: Tours) -> float | None:
        """C_d * energy + C_t * makespan of the earliest schedule; None on a cycle, battery or deadline."""
        timed = self.timeline(tours)
        return None if timed is None else timed.objective

    def timeline(self, tours: Tours) -> Timeline | None:
        """The earliest schedule: each task starts when its last agent arrives (None if it breaks a rule)."""
        n = self.problem.n_tasks
        need = [0] * n
        for tour in tours:
            for i in tour:
                need[i] += 1
        arrived, latest, start = [0] * n, [0.0] * n, [0.0] * n
        waiting: list[list[int]] = [[] for _ in range(n)]
        pos, ready, node = [0] * len(tours), [0.0] * len(tours), [self.s] * len(tours)
        stack, makespan, done, order = list(range(len(tours))), 0.0, 0, []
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
                order.append(task)
                for b in waiting[task]:
                    ready[b] = start[task] + self.stay[self.types[b]][task]
                    node[b], pos[b] = task, pos[b] + 1
                    stack.append(b)
        if done < len(tours) or makespan > self.horizon:
            return None  # some agent waits on a task that waits on it: a precedence cycle
        energy = [self._tour_energy(a, tour) for a, tour in enumerate(tours)]
        if any(e > self.limit[self.types[a]] for a, e in enumerate(energy)):
            return None
        objective = self.cd * sum(energy) + self.ct * makespan
        return Timeline(objective, start, order, energy, makespan)

    def _tour_energy(self, a: int, tour: list[int]) -> float:
        """Travel energy of agent a's tour (0 when it stays home)."""
        k, here, e = self.types[a], self.s, 0.0
        for nxt in [*tour, self.u] if tour else []:
            e, here = e + self.spend[k][here][nxt], nxt
        return e

    def ruin(self, tours: Tours, tasks: list[int], rng: np.random.Generator) -> list[int]:
        """Remove related tasks, by one of the RUINS relations drawn at random; return them."""
        return self.ruin_by(RUINS[int(rng.integers(len(RUINS)))], tours, tasks, rng)

    def ruin_by(self, kind: str, tours: Tours, tasks: list[int], rng: np.random.Generator) -> list[int]:
        """Remove tasks related by `kind` (see RUINS) from every tour; return them."""
        if kind == "near":
            return super().ruin(tours, tasks, rng)
        size = self.ruin_size(tasks, rng)
        seed = tasks[int(rng.integers(len(tasks)))]
        if kind == "time":
            timed = self.timeline(tours)
            if timed is None:
                return super().ruin(tours, tasks, rng)
            at = timed.start[seed]
            return self.remove(tours, sorted(tasks, key=lambda j: abs(timed.start[j] - at))[:size])
        if kind == "agents":
            shared = {j for tour in tours if seed in tour for j in tour}
            return self.remove(tours, [j for j in self.near[seed] if j in shared][:size])
        busy = [a for a, tour in enumerate(tours) if tour]  # "run"
        tour = tours[busy[int(rng.integers(len(busy)))]]
        first = int(rng.integers(max(1, len(tour) - size + 1)))
        return self.remove(tours, list(tour[first : first + size]))

    def recreate(self, tours: Tours, removed: list[int], rng: np.random.Generator) -> bool:
        """Put each task back with a whole minimal team, the team and its places priced together.

        Tasks go back largest (smallest) team first, so a large team finds its agents free before
        the small ones take their places; ties in random order.

        Every member of a team at a common start T: a member's place adds energy, and the plan's
        makespan grows to at least T plus the longest path from the task to the end through the
        member's next task. For a few values of T each type's cheapest members that arrive by T are
        chosen; the TRIES cheapest choices over all minimal teams are scheduled exactly, and the
        best of them is kept (a choice that closes a precedence cycle is dropped).
        """
        order = list(removed)
        rng.shuffle(order)
        order.sort(key=lambda i: -self.team_size[i])  # the largest teams first, ties in random order
        timed = self.timeline(tours)
        for task in order:
            if timed is None:
                return False
            options = self._options(tours, task, timed, self._tails(tours, timed))
            ranked = sorted(
                (c for team in self.pre.teams[task] for c in self._choices(team, options, timed.makespan)),
                key=lambda c: c[0],
            )
            best: tuple[Tours, Timeline] | None = None
            for _, picks in ranked[:TRIES]:
                trial = [list(t) for t in tours]
                for a, p in picks:
                    trial[a].insert(p, task)
                new = self.timeline(trial)
                if new is not None and (best is None or new.objective < best[1].objective):
                    best = (trial, new)
            if best is None:
                return False
            tours[:], timed = best
        return True

    def _tails(self, tours: Tours, timed: Timeline) -> list[float]:
        """Per task the longest time from its start to the plan's end (its members' paths to u)."""
        nexts: list[list[tuple[int, int]]] = [[] for _ in range(self.problem.n_tasks)]
        for a, tour in enumerate(tours):
            for p, i in enumerate(tour):
                nexts[i].append((self.types[a], tour[p + 1] if p + 1 < len(tour) else self.u))
        tail = [0.0] * (self.problem.n_tasks + 2)  # the depots' stay 0
        for i in reversed(timed.order):
            tail[i] = max(self.stay[k][i] + self.travel[k][i][y] + tail[y] for k, y in nexts[i])
        return tail

    def _options(
        self, tours: Tours, task: int, timed: Timeline, tail: list[float]
    ) -> dict[int, list[list[Option]]]:
        """Per agent type, per agent of it, the places for `task`: (energy, arrival, tail, agent, place)."""
        out: dict[int, list[list[Option]]] = {}
        start, s, u = timed.start, self.s, self.u
        for a, tour in enumerate(tours):
            k = self.types[a]
            if task in tour:
                continue
            spend, travel, stay = self.spend[k], self.travel[k], self.stay[k]
            room = self.limit[k] - timed.energy[a]
            places: list[Option] = []
            nodes = [s, *tour, u]
            for p in range(len(nodes) - 1):
                x, y = nodes[p], nodes[p + 1]
                added = spend[x][task] + spend[task][y] - (spend[x][y] if tour else 0.0)
                if added > room:
                    continue
                head = (0.0 if x == s else start[x] + stay[x]) + travel[x][task]
                after = stay[task] + travel[task][y] + tail[y]
                places.append((added, head, after, a, p))
            if places:
                out.setdefault(k, []).append(places)
        return out

    def _choices(
        self, team: np.ndarray, options: dict[int, list[list[Option]]], makespan: float
    ) -> list[tuple[float, list[tuple[int, int]]]]:
        """Priced member choices for one team: per common start T, each type's cheapest members by T."""
        need = {k: int(c) for k, c in enumerate(team) if c > 0}
        if any(len(options.get(k, [])) < c for k, c in need.items()):
            return []
        first = max(sorted(min(o[1] for o in agent) for agent in options[k])[c - 1] for k, c in need.items())
        heads = sorted({o[1] for k in need for agent in options[k] for o in agent if o[1] >= first})
        if len(heads) > STARTS:  # a spread of common starts, always the earliest one
            heads = [heads[int(j)] for j in np.linspace(0, len(heads) - 1, STARTS)]
        out: dict[tuple[tuple[int, int], ...], float] = {}
        for at in heads:
            picks = self._members(need, options, at, makespan)
            if picks is None:
                continue
            end = max(o[1] for o in picks) + max(o[2] for o in picks)
            price = self.cd * sum(o[0] for o in picks) + self.ct * max(0.0, end - makespan)
            key = tuple(sorted((o[3], o[4]) for o in picks))
            out[key] = min(price, out.get(key, np.inf))
        return [(price, list(key)) for key, price in out.items()]

    def _members(
        self, need: dict[int, int], options: dict[int, list[list[Option]]], at: float, makespan: float
    ) -> list[Option] | None:
        """Per type the `need` agents whose best place arriving by `at` is cheapest (None if too few)."""

        def price(o: Option) -> float:
            return self.cd * o[0] + self.ct * max(0.0, at + o[2] - makespan)

        picks: list[Option] = []
        for k, c in need.items():
            best = [min(fit, key=price) for agent in options[k] if (fit := [o for o in agent if o[1] <= at])]
            if len(best) < c:
                return None
            best.sort(key=price)
            picks.extend(best[:c])
        return picks
