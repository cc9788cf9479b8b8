"""Greedy insertion in a given task order, on plain Python lists: the annealing calls it thousands of times.

Each task in turn gets the minimal valid team, and the agents for it, that add the least to
C_d * energy + C_t * makespan so far (agents picked by earliest arrival or least extra energy,
whichever scores best); the balanced variant (the sweep algorithm's rule) takes the cheapest team
that fits and the agents with the least spent battery. Numpy indexing costs about a microsecond per
scalar, which made one 20-task plan take 5 ms; the tables here are nested lists built once per
problem.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from capreq.allocate._plans import Route
from capreq.allocate._problem import TOL, AllocationProblem
from capreq.allocate._teams import Preprocessed


@dataclass
class _Agent:
    """One agent's state while routes are built."""

    kind: int
    node: int
    free_at: float = 0.0  # when it can leave its node
    energy: float = 0.0
    path: list[int] = field(default_factory=list)


_RULES = (
    lambda f: (f[0], f[1]),
    lambda f: (f[1], f[0]),
    lambda f: (f[2].energy, f[0]),
)


class Greedy:
    """Greedy plans of one problem; `plan(order)` serves the tasks in that order."""

    def __init__(self, problem: AllocationProblem, pre: Preprocessed, balanced: bool = False) -> None:
        """Copy the tables the insertion reads into nested lists.

        `balanced`: the sweep algorithm's rule instead of the scores: each task gets its cheapest team
        (least energy per metre, summed over members) that still fits the batteries, each member the
        agent of its type with the least spent battery. It spreads the load where batteries are tight.
        """
        self.balanced = balanced
        self.start, self.terminal = problem.start, problem.terminal
        self.fleet = [int(n) for n in problem.fleet]
        self.travel = problem.travel_time.tolist()
        self.spend = problem.travel_energy.tolist()
        self.stay = problem.task_time.tolist()
        self.limit = [float(x) * (1 + TOL) + TOL for x in problem.energy_limit]
        self.type_model = problem.energy_model == "type"
        self.weights = problem.energy_weight, problem.time_weight
        needs = problem.needs_team()
        # per task its candidate teams as [(type, count), ...]; None for a task no team serves
        self.teams = [
            [[(int(k), int(c)) for k, c in enumerate(team) if c > 0] for team in pre.teams[i]]
            if needs[i]
            else None
            for i in range(problem.n_tasks)
        ]
        if balanced:  # cheapest teams first: energy of one metre for the team, from the depot's legs
            per_m = problem.travel_energy[:, problem.start, :].sum(axis=1).tolist()
            self.teams = [
                None if teams is None else sorted(teams, key=lambda t: sum(per_m[k] * c for k, c in t))
                for teams in self.teams
            ]

    def plan(self, order: list[int]) -> list[Route] | None:
        """Routes serving the tasks in `order`; None when some task finds no team."""
        s, u = self.start, self.terminal
        agents = [_Agent(k, s, path=[s]) for k, n in enumerate(self.fleet) for _ in range(n)]
        by_type = [[a for a in agents if a.kind == k] for k in range(len(self.fleet))]
        makespan = 0.0
        type_energy = [0.0] * len(self.fleet)
        for task in order:
            teams = self.teams[task]
            if teams is None:
                continue
            best = None
            for team in teams:
                pick = self._pick(by_type, team, task, makespan, type_energy)
                if pick is not None and (best is None or pick[0] < best[0]):
                    best = pick
                if best is not None and self.balanced:
                    break  # the cheapest team that fits
            if best is None:
                return None
            _, begin, chosen = best
            for agent in chosen:
                k = agent.kind
                type_energy[k] += self._leg(agent, task)
                agent.energy += self.spend[k][agent.node][task]
                agent.node, agent.free_at = task, begin + self.stay[k][task]
                agent.path.append(task)
                makespan = max(makespan, agent.free_at + self.travel[k][task][u])
        return [(a.kind, [*a.path, u]) for a in agents if len(a.path) > 1]

    def _leg(self, agent: _Agent, task: int) -> float:
        """Change of the agent's total energy (its return to u included) when it also serves task."""
        e, u = self.spend[agent.kind], self.terminal
        back = 0.0 if agent.node == self.start else e[agent.node][u]
        return e[agent.node][task] + e[task][u] - back

    def _fits(self, agent: _Agent, task: int, type_energy: list[float]) -> bool:
        """Can the agent also serve task and still get home within its (or its type's) energy limit?"""
        if self.type_model:
            return type_energy[agent.kind] + self._leg(agent, task) <= self.limit[agent.kind]
        e = self.spend[agent.kind]
        return agent.energy + e[agent.node][task] + e[task][self.terminal] <= self.limit[agent.kind]

    def _pick(
        self,
        by_type: list[list[_Agent]],
        team: list[tuple[int, int]],
        task: int,
        makespan: float,
        type_energy: list[float],
    ) -> tuple[float, float, list[_Agent]] | None:
        """Agents for `team` at `task`: score each selection rule by its objective increase; best wins."""
        u = self.terminal
        options = []
        for k, count in team:
            fits = [
                (self._arrival(a, task), self._leg(a, task), a)
                for a in by_type[k]
                if self._fits(a, task, type_energy)
            ]
            if len(fits) < count:
                return None
            options.append((fits, count))
        best = None
        # scored: 0 earliest arrival first, 1 least extra energy first; balanced: 2 least spent battery
        # first (spreads the load over a type's agents, which finds plans where batteries are tight)
        for key in _RULES[2:] if self.balanced else _RULES[:2]:
            chosen: list[tuple[float, float, _Agent]] = []
            for fits, count in options:
                chosen.extend(sorted(fits, key=key)[:count])
            begin = max(arrive for arrive, _, _ in chosen)
            finish = max(begin + self.stay[a.kind][task] + self.travel[a.kind][task][u] for _, _, a in chosen)
            energy = sum(leg for _, leg, _ in chosen)
            energy_weight, time_weight = self.weights
            score = (
                energy_weight * energy + time_weight * max(0.0, finish - makespan) + 1e-6 * begin
            )  # earlier starts break ties: they leave room for later tasks
            if best is None or score < best[0]:
                best = (score, begin, [a for _, _, a in chosen])
        return best

    def _arrival(self, agent: _Agent, task: int) -> float:
        """When the agent can be at task if it leaves now."""
        return agent.free_at + self.travel[agent.kind][agent.node][task]
