"""What the plan-level search needs of an engine: tables, the fleet's agents, the nearest-task ruin."""

from __future__ import annotations

import math

import numpy as np

from capreq.allocate._plans import Route
from capreq.allocate._problem import TOL, AllocationProblem
from capreq.allocate._teams import Preprocessed

MAX_RUIN = 12  # most tasks removed in one step

Tours = list[list[int]]  # per agent its tasks in order (no depots); agents in fleet order


class Engine:
    """The shared tables and moves; `cost` and `recreate` are the engine's own."""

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

    def ruin_size(self, tasks: list[int], rng: np.random.Generator) -> int:
        """How many tasks one step removes: uniform in 1..MAX_RUIN (at most a third of the tasks)."""
        return int(rng.integers(1, min(MAX_RUIN, max(2, len(tasks) // 3)) + 1))

    def ruin(self, tours: Tours, tasks: list[int], rng: np.random.Generator) -> list[int]:
        """Remove a seed task and its nearest served neighbours from every tour; return them."""
        size = self.ruin_size(tasks, rng)
        seed = tasks[int(rng.integers(len(tasks)))]
        chosen = set(tasks)
        return self.remove(tours, [j for j in self.near[seed] if j in chosen][:size])

    @staticmethod
    def remove(tours: Tours, removed: list[int]) -> list[int]:
        """Take `removed` out of every tour; return it."""
        gone = set(removed)
        for tour in tours:
            tour[:] = [i for i in tour if i not in gone]
        return removed

    def cost(self, tours: Tours) -> float | None:  # pragma: no cover - overridden
        """C_d * energy + C_t * makespan, None when the plan breaks a rule."""
        raise NotImplementedError

    def recreate(
        self, tours: Tours, removed: list[int], rng: np.random.Generator
    ) -> bool:  # pragma: no cover - overridden
        """Put the removed tasks back; False when one fits nowhere."""
        raise NotImplementedError

    def polish(self, tours: Tours, deadline: float) -> Tours:
        """A local descent on a new best plan (none by default)."""
        return tours
