"""Configurations: the sets of teams that can work at one moment, priced by a dynamic programme.

At every moment of a plan the tasks in progress, each with its team, hold no more agents of a type
than the fleet has. Give each configuration S (such a set of (task, team) pairs) the time x_S the plan
spends in it: the times add up to at most t_u, less the time before the first task can start and
after the last one can end (no task is in progress then), and each task is in progress with its team
for at least the shortest task time of its members. The least t_u of that LP bounds the makespan of
every plan; it sees what the per-type work rows cannot: tasks that cannot overlap because together
they need more agents of some type than there are (three of four of a type, twice), however the
others are spread. The type-flow LP (capreq.allocate._bounds._flow) takes these columns, tied to its
team choices, so the bound couples the teams' energy with the makespan they force.

There are far too many configurations to list; they are generated: given the LP's duals on the
task rows, the configuration of largest dual weight is a multi-dimensional knapsack over the
fleet's agent counts, solved exactly by a dynamic programme over the usage vectors (prod(n_k + 1)
states). A configuration whose weight exceeds the dual of the time row enters the LP.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from capreq.allocate._problem import AllocationProblem
from capreq.allocate._teams import Preprocessed

MAX_STATES = 50_000  # usage vectors beyond which configurations are not priced (the bound stands without)
PRICED = 12  # configurations added per pricing round (the best end states' sets)
PRICE_EPS = 1e-7  # a configuration enters when its weight beats the time row's dual by this much


@dataclass
class Pricer:
    """The usage-vector lattice of the fleet and, per (task, team) choice, its shift in that lattice."""

    choices: list[tuple[int, int]]  # (task, team index) per choice, in the LP's order
    usage: np.ndarray  # (C, K) agents of each type a choice holds
    duration: np.ndarray  # (C,) least time its task is in progress with that team
    sources: list[np.ndarray]  # per choice: states that can take it
    targets: list[np.ndarray]  # per choice: the state each source moves to
    shift: np.ndarray  # (C,) index offset of each choice in the lattice
    n_states: int

    def best(self, weight: np.ndarray, count: int = PRICED) -> list[list[int]]:
        """Up to `count` configurations (lists of choice indices) of largest total weight.

        Exact for the first: every set of choices with at most one team per task and usage within
        the fleet is a path through the lattice, task by task.
        """
        value = np.full(self.n_states, -np.inf)
        value[0] = 0.0
        picks: list[tuple[int, np.ndarray]] = []  # per task step: the choice taken at each state (-1 none)
        by_task: dict[int, list[int]] = {}
        for c, (i, _) in enumerate(self.choices):
            if weight[c] > PRICE_EPS:
                by_task.setdefault(i, []).append(c)
        for i, cs in by_task.items():
            new = value.copy()
            took = np.full(self.n_states, -1, dtype=np.int64)
            for c in cs:
                src, dst = self.sources[c], self.targets[c]
                cand = value[src] + weight[c]
                better = cand > new[dst]
                new[dst[better]] = cand[better]
                took[dst[better]] = c
            picks.append((i, took))
            value = new
        order = np.argsort(-value)[:count]
        out = []
        for end in order:
            if not np.isfinite(value[end]) or value[end] <= PRICE_EPS:
                break
            out.append(self._trace(int(end), picks))
        return out

    def _trace(self, state: int, picks: list[tuple[int, np.ndarray]]) -> list[int]:
        """The choices on the path that ends at `state`."""
        chosen = []
        for _, took in reversed(picks):
            c = int(took[state])
            if c >= 0:
                chosen.append(c)
                state -= int(self.shift[c])
        return chosen[::-1]


def make_pricer(
    problem: AllocationProblem, pre: Preprocessed, choices: list[tuple[int, int]]
) -> Pricer | None:
    """The lattice and shifts for `choices`; None when the fleet has too many usage vectors."""
    fleet = problem.fleet.astype(np.int64)
    radix = fleet + 1
    n_states = int(np.prod(radix))
    if n_states > MAX_STATES or not choices:
        return None
    stride = np.concatenate([[1], np.cumprod(radix[:-1])]).astype(np.int64)
    digits = (np.arange(n_states)[:, None] // stride[None, :]) % radix[None, :]
    usage = np.array([pre.teams[i][n] for i, n in choices], dtype=np.int64).reshape(-1, problem.n_types)
    sources, targets = [], []
    for c in usage:
        src = np.flatnonzero(np.all(digits + c[None, :] <= fleet[None, :], axis=1))
        sources.append(src)
        targets.append(src + int(c @ stride))
    duration = np.array(
        [float(problem.task_time[pre.teams[i][n] > 0, i].min()) for i, n in choices], dtype=float
    )
    return Pricer(list(choices), usage, duration, sources, targets, usage @ stride, n_states)


def idle_time(problem: AllocationProblem, pre: Preprocessed, earliest: np.ndarray) -> float:
    """Time of every plan with no task in progress: before the first can start, after the last ends.

    No task starts before its earliest start, and the members of the last task to end still travel
    from it to u, each by at least the least time of a type that may serve it.
    """
    tasks = np.flatnonzero(problem.needs_team())
    if not len(tasks):
        return 0.0
    u = problem.terminal
    first = float(earliest[tasks].min())
    back = np.where(pre.team_ub[:, tasks] > 0, pre.time_sp[:, tasks, u], np.inf).min(axis=0)
    last = float(back.min())
    return first + (last if np.isfinite(last) else 0.0)


class ConfigurationColumns:
    """The configuration columns of an LP in HiGHS: their rows, the columns so far, their pricing.

    Rows: per choice c, sum of x_S over S holding c >= duration_c * z_c; and t_u - sum_S x_S >= the
    idle time. The first columns are the single choices, so the rows hold from the start.
    """

    def __init__(
        self, h: Any, pricer: Pricer, choice_col: int, t_col: int, idle: float, horizon: float
    ) -> None:
        self.pricer, self.horizon = pricer, horizon
        n_rows = int(h.getNumRow())
        n_choices = len(pricer.choices)
        self.cover_rows = np.arange(n_rows, n_rows + n_choices, dtype=np.int32)
        self.time_row = n_rows + n_choices
        h.addRows(
            n_choices,
            np.zeros(n_choices),
            np.full(n_choices, np.inf),
            n_choices,
            np.arange(n_choices, dtype=np.int32),
            np.arange(choice_col, choice_col + n_choices, dtype=np.int32),
            -pricer.duration,
        )
        one = np.array([0], np.int32)
        h.addRows(1, np.array([idle]), np.array([np.inf]), 1, one, np.array([t_col], np.int32), np.ones(1))
        self.added = 0
        self._add(h, [[c] for c in range(n_choices)])

    def _add(self, h: Any, sets: list[list[int]]) -> None:
        """Columns x_S >= 0, cost 0, +1 in each of S's cover rows, -1 in the time row."""
        starts: list[int] = []
        index: list[int] = []
        value: list[float] = []
        for chosen in sets:
            starts.append(len(index))
            index += [int(self.cover_rows[c]) for c in chosen] + [self.time_row]
            value += [1.0] * len(chosen) + [-1.0]
        n = len(sets)
        h.addCols(
            n,
            np.zeros(n),
            np.zeros(n),
            np.full(n, np.inf),
            len(index),
            np.array(starts, np.int32),
            np.array(index, np.int32),
            np.array(value),
        )
        self.added += n

    def price(self, h: Any) -> tuple[int, float]:
        """Add the configurations the duals price in; (how many, the Lagrangian correction <= 0).

        With row duals y, a configuration's reduced cost is its time-row dual minus its choices'
        cover duals. The LP over every configuration is at least the current value plus the least
        reduced cost times the most time the configurations can take (the horizon).
        """
        duals = np.asarray(h.getSolution().row_dual)
        weight = duals[self.cover_rows]
        sigma = float(duals[self.time_row])
        sets = self.pricer.best(weight)
        if not sets:
            return 0, 0.0
        best = float(weight[sets[0]].sum())
        fresh = [s for s in sets if float(weight[s].sum()) > sigma + PRICE_EPS]
        if fresh:
            self._add(h, fresh)
        return len(fresh), min(0.0, sigma - best) * self.horizon
