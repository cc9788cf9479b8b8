"""The type-flow bound: each type's visits as an arc flow from s to u, teams chosen fractionally.

Every agent of type k enters each task it visits along one leg and leaves it along another, and its
route starts at s and ends at u. Summed over a type's agents, the legs form a flow x_kij with, at
each task, inflow = outflow = the agents of type k its team holds; at most n_k units leave s. So
any plan's energy is at least the least-cost such flow (an LP: the team of each task a convex
combination of its minimal teams). Rows tie it to the makespan: a type's legs and task times fit
r_k * t_u, r_k the routes leaving s (written n_k t_u - least_t (n_k - r_k): an agent that stays home
works for none of it), its legs' energy fits its routes' batteries, and t_u is at least each chosen
team's earliest start plus its tail. The objective C_d * energy + C_t * t_u of that LP bounds every
plan's from below (of minimal teams, which hold an optimum). Where the visit floor charges half the
cheapest legs in and out of each visit, the flow pays for every leg and for each route's depot legs.

Between LP rounds, sets of tasks a type's flow reaches with less of it from s than a task of the set
needs are cut off: islands of the support first (cheap), then every violated set, by a minimum cut
per type and task (`_min_cut`). Then the configurations of `_configurations` join: the tasks in
progress at one moment hold no more agents than the fleet has, which the per-type rows cannot see.
Their columns are priced in among further cuts; until no column prices in, the LP's value less the
horizon times the least reduced cost is what is proved (a Lagrangian bound), so the bound holds
whenever the time runs out.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from capreq.allocate._bounds._configurations import ConfigurationColumns, idle_time, make_pricer
from capreq.allocate._bounds._horizon import make_bounds
from capreq.allocate._bounds._min_cut import islands, violated_sets
from capreq.allocate._problem import AllocationProblem
from capreq.allocate._solvers import highs_threads, quiet_banner
from capreq.allocate._teams import Preprocessed

MAX_ARCS = 200_000  # flow columns beyond which the LP is not built (the other bounds stand)
ROUNDS = 400  # LP rounds with island cuts and configuration columns added between them


@dataclass
class FlowBound:
    """The LP's proved lower bound on C_d * energy + C_t * t_u and its parts at the optimum."""

    bound: float
    energy: float
    makespan: float
    seconds: float


@dataclass(frozen=True)
class FlowParts:
    """Which strengthenings of the LP to use (all by default; the others measure what each adds)."""

    min_cuts: bool = True  # exact cut separation after the islands
    configurations: bool = True  # configuration columns
    route_work: bool = True  # work rows that charge the agents left at home


def flow_bound(
    problem: AllocationProblem,
    pre: Preprocessed,
    floor_makespan: float,
    seconds: float,
    threads: int = 1,
    parts: FlowParts = FlowParts(),  # frozen: one shared default is safe
) -> FlowBound | None:
    """Solve the type-flow LP within `seconds`; None when it does not apply or did not finish.

    Parameters
    ----------
    problem, pre : AllocationProblem, Preprocessed
        The problem and its minimal teams (every minimal team listed, triangle inequality).
    floor_makespan : float
        A proved lower bound on t_u.
    seconds : float
        Time limit of the LP.
    threads : int, default 1
        HiGHS threads.
    parts : FlowParts, default all
        The strengthenings to use (leaving some out measures what each adds).

    Returns
    -------
    FlowBound or None
        None without a listed team set, with too many arcs, or when the LP stops unsolved.

    Examples
    --------
    One task 10 m from the depot that needs two agents: both go out and back (40 energy) and the
    task starts at 10 s, lasts 5 s and its agents are back at 25 s, so the bound is the optimum, 65:

    >>> import numpy as np
    >>> from capreq.allocate import AllocationProblem
    >>> from capreq.allocate._teams import preprocess
    >>> legs = np.array([[[0.0, 10.0, 10.0], [10.0, 0.0, 0.0], [10.0, 0.0, 0.0]]])
    >>> problem = AllocationProblem([[1.0]], [[2.0]], [3], legs, [[5.0]], legs, [100.0])
    >>> found = flow_bound(problem, preprocess(problem), 0.0, 5.0)
    >>> round(found.bound, 3), round(found.energy, 3), round(found.makespan, 3)
    (65.0, 40.0, 25.0)
    """
    began = time.perf_counter()
    tasks = [int(i) for i in np.flatnonzero(problem.needs_team())]
    if not (pre.team_set and pre.exact_minimal and tasks):
        return None
    lp = _Layout(problem, pre, tasks, parts)
    if lp.n_arcs > MAX_ARCS:
        return None
    solved = _solve(problem, pre, lp, floor_makespan, seconds, threads)
    if solved is None:
        return None
    bound, energy, makespan = solved
    return FlowBound(bound, energy, makespan, time.perf_counter() - began)


class _Layout:
    """Columns: arcs (k, i, j) between s, the tasks type k may serve and u; team choices; t_u."""

    def __init__(
        self, problem: AllocationProblem, pre: Preprocessed, tasks: list[int], parts: FlowParts
    ) -> None:
        self.parts = parts
        s, u = problem.start, problem.terminal
        self.serves = np.zeros((problem.n_types, problem.n_tasks), bool)
        for i in tasks:
            self.serves[:, i] = pre.teams[i].max(axis=0) > 0
        arcs = []
        for k in range(problem.n_types):
            mine = [int(i) for i in np.flatnonzero(self.serves[k])]
            arcs += [(k, i, j) for i in [s, *mine] for j in [*mine, u] if i != j and not (i == s and j == u)]
        self.arcs = np.array(arcs, dtype=np.int64).reshape(-1, 3)
        self.n_arcs = len(self.arcs)
        self.choices = [(i, n) for i in tasks for n in range(len(pre.teams[i]))]
        self.t_col = self.n_arcs + len(self.choices)


def _solve(
    problem: AllocationProblem,
    pre: Preprocessed,
    lp: _Layout,
    floor_makespan: float,
    seconds: float,
    threads: int,
) -> tuple[float, float, float] | None:
    """(bound, energy, t_u) of the LP by HiGHS, or None when it did not solve to optimality."""
    import highspy  # the solver stack loads on first use, not with capreq.allocate

    inf = highspy.kHighsInf
    k_of, i_of, j_of = lp.arcs[:, 0], lp.arcs[:, 1], lp.arcs[:, 2]
    energy = problem.travel_energy[k_of, i_of, j_of].astype(float)
    travel = problem.travel_time[k_of, i_of, j_of].astype(float)
    n_cols = lp.t_col + 1
    cost = np.zeros(n_cols)
    cost[: lp.n_arcs] = problem.energy_weight * energy
    cost[lp.t_col] = problem.time_weight
    upper = np.full(n_cols, inf)
    upper[lp.n_arcs : lp.t_col] = 1.0
    lower = np.zeros(n_cols)
    lower[lp.t_col] = max(floor_makespan, 0.0)
    if problem.horizon_s is not None:
        upper[lp.t_col] = problem.horizon_s
    least_t = max(floor_makespan, 0.0) if lp.parts.route_work else 0.0
    rows = _rows(problem, pre, lp, energy, travel, least_t)
    with quiet_banner():
        h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("threads", highs_threads(threads))
    h.addVars(n_cols, lower, upper)
    h.changeColsCost(n_cols, np.arange(n_cols, dtype=np.int32), cost)
    rows.into(h)
    ends = time.perf_counter() + seconds
    found = _rounds(problem, pre, lp, h, energy, None, ends)
    if found is None:
        return None
    # the island cuts first, on the plain flow (its fractional support shows the islands best); then
    # the configurations, priced in among further cuts
    columns = _configurations(problem, pre, lp, h)
    if columns is not None and time.perf_counter() < ends:
        more = _rounds(problem, pre, lp, h, energy, columns, ends)
        if more is not None and more[0] > found[0]:
            found = more
    return found


def _rounds(
    problem: AllocationProblem,
    pre: Preprocessed,
    lp: _Layout,
    h: Any,
    energy: np.ndarray,
    columns: ConfigurationColumns | None,
    ends: float,
) -> tuple[float, float, float] | None:
    """LP rounds until nothing is cut off or priced in: the best proved (bound, energy, t_u)."""
    import highspy  # the solver stack loads on first use, not with capreq.allocate

    found: tuple[float, float, float] | None = None
    for _ in range(ROUNDS):
        # HiGHS holds an LP to its time limit on the model's total run time, over every run
        h.setOptionValue("time_limit", h.getRunTime() + max(0.05, ends - time.perf_counter()))
        h.run()
        if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            break  # the last bound (fewer cuts or columns, a relaxation of this LP) stands
        x = np.asarray(h.getSolution().col_value)
        # the LP's value is its optimum up to the solver's tolerances: shave a hair off to stay below
        value = float(h.getInfo().objective_function_value)
        cuts = _island_cuts(problem, pre, lp, x)
        priced, short = columns.price(h) if columns is not None else (0, 0.0)
        value += short  # below the LP over every configuration until none prices in
        here = value - 1e-7 * (1.0 + abs(value)), float(energy @ x[: lp.n_arcs]), float(x[lp.t_col])
        if found is None or here[0] > found[0]:
            found = here
        if not (cuts.lower or priced) or time.perf_counter() >= ends:
            break
        if cuts.lower:
            cuts.into(h)
    return found


def _configurations(
    problem: AllocationProblem, pre: Preprocessed, lp: _Layout, h: object
) -> ConfigurationColumns | None:
    """The configuration rows and first columns in the LP (None when the fleet's lattice is too large)."""
    pricer = make_pricer(problem, pre, lp.choices) if lp.parts.configurations else None
    if pricer is None:
        return None
    bounds = make_bounds(problem, pre, None)
    idle = idle_time(problem, pre, bounds.earliest)
    return ConfigurationColumns(h, pricer, lp.n_arcs, lp.t_col, idle, bounds.horizon)


def _island_cuts(problem: AllocationProblem, pre: Preprocessed, lp: _Layout, x: np.ndarray) -> _Rows:
    """Rows cutting off islands: task sets a type's flow reaches with less of it from s than it needs.

    Every agent of type k that visits a task t of a set S enters S from outside, so the flow into S
    is at least t's visits by type k. First the cheap test: per type, a connected set of tasks of
    the LP's support joined only by flow among themselves gets only what comes from s. When that
    finds nothing, the violated sets are found exactly, by a minimum s-t cut per type and task
    (capreq.allocate._bounds._min_cut). Each set S gives the row flow into S >= t's visits.
    """
    m = problem.n_tasks
    visits = np.zeros((problem.n_types, m))
    for c, (i, n) in enumerate(lp.choices):
        visits[:, i] += x[lp.n_arcs + c] * pre.teams[i][n]
    flow = x[: lp.n_arcs]
    found = islands(lp.arcs, flow, visits, lp.serves, m)
    if not found and lp.parts.min_cuts:
        found = violated_sets(lp.arcs, flow, visits, problem.start, m + 2)
    k_of, i_of, j_of = lp.arcs[:, 0], lp.arcs[:, 1], lp.arcs[:, 2]
    cuts = _Rows()
    for k, sink, members in found:
        inside = np.zeros(m + 2, bool)
        inside[members] = True
        entering = np.flatnonzero((k_of == k) & ~inside[i_of] & inside[j_of])
        team = [
            (lp.n_arcs + c, -float(pre.teams[i][n][k]))
            for c, (i, n) in enumerate(lp.choices)
            if i == sink and pre.teams[i][n][k] > 0
        ]
        cuts.add([*((a, 1.0) for a in entering), *team], 0.0, np.inf)
    return cuts


def _rows(
    problem: AllocationProblem,
    pre: Preprocessed,
    lp: _Layout,
    energy: np.ndarray,
    travel: np.ndarray,
    least_t: float,
) -> _Rows:
    """Flow conservation per type and task, routes, batteries, work, one team per task, t_u's reach.

    least_t is a proved lower bound on t_u (the work rows lean on it).
    """
    inf = np.inf
    s = problem.start
    k_of, i_of, j_of = lp.arcs[:, 0], lp.arcs[:, 1], lp.arcs[:, 2]
    rows = _Rows()
    choice_of: dict[int, list[int]] = {}
    for c, (i, _) in enumerate(lp.choices):
        choice_of.setdefault(i, []).append(lp.n_arcs + c)
    bounds = make_bounds(problem, pre, None)
    for k, i in zip(*np.nonzero(lp.serves), strict=True):  # inflow = outflow = the team's agents of type k
        members = pre.teams[i][:, k]  # agents of type k in each of the task's minimal teams
        team = [(col, -float(c)) for col, c in zip(choice_of[i], members, strict=True) if c > 0]
        rows.add([*((a, 1.0) for a in np.flatnonzero((k_of == k) & (j_of == i))), *team], 0.0, 0.0)
        rows.add([*((a, 1.0) for a in np.flatnonzero((k_of == k) & (i_of == i))), *team], 0.0, 0.0)
    for k in range(problem.n_types):
        mine = np.flatnonzero(k_of == k)
        if not len(mine):
            continue
        leaving = mine[i_of[mine] == s]
        rows.add([(a, 1.0) for a in leaving], -inf, float(problem.fleet[k]))  # at most n_k routes
        if problem.energy_model == "agent":  # each route within one battery
            battery = float(problem.energy_limit[k])
            rows.add([*((a, energy[a]) for a in mine), *((a, -battery) for a in leaving)], -inf, 0.0)
        else:
            rows.add([(a, energy[a]) for a in mine], -inf, float(problem.energy_limit[k]))
        work: list[tuple[Any, Any]] = [(a, travel[a]) for a in mine]
        work += [
            (lp.n_arcs + c, float(pre.teams[i][n][k] * problem.task_time[k, i]))
            for c, (i, n) in enumerate(lp.choices)
            if pre.teams[i][n][k] > 0
        ]
        # the work fits r_k * t_u, r_k the routes leaving s (an agent that stays home works for none of
        # it); linear as n_k t_u - least_t (n_k - r_k), since t_u >= least_t and r_k <= n_k
        n_k = float(problem.fleet[k])
        idle = [(a, -least_t) for a in leaving]
        rows.add([*work, *idle, (lp.t_col, -n_k)], -inf, -least_t * n_k)
    for i, cols in choice_of.items():
        rows.add([(col, 1.0) for col in cols], 1.0, 1.0)  # one team (a convex combination)
        reach = bounds.team_start[i] + bounds.team_tail[i]
        rows.add([*((col, -float(r)) for col, r in zip(cols, reach, strict=True)), (lp.t_col, 1.0)], 0.0, inf)
    return rows


class _Rows:
    """Rows gathered as sparse entries, added to HiGHS in one call."""

    def __init__(self) -> None:
        self.starts: list[int] = []
        self.index: list[int] = []
        self.value: list[float] = []
        self.lower: list[float] = []
        self.upper: list[float] = []

    def add(self, entries: list[tuple[Any, Any]], lower: float, upper: float) -> None:
        """One row lower <= sum value * column <= upper (entries of one column are summed)."""
        merged: dict[int, float] = {}
        for col, v in entries:
            merged[int(col)] = merged.get(int(col), 0.0) + float(v)
        self.starts.append(len(self.index))
        self.index += list(merged)
        self.value += list(merged.values())
        self.lower.append(lower)
        self.upper.append(upper)

    def into(self, h: object) -> None:
        """Add every row to the HiGHS model."""
        status = h.addRows(  # type: ignore[attr-defined]
            len(self.lower),
            np.array(self.lower),
            np.array(self.upper),
            len(self.index),
            np.array(self.starts, dtype=np.int32),
            np.array(self.index, dtype=np.int32),
            np.array(self.value),
        )
        if status.name != "kOk":  # a refused row would leave an LP that proves nothing
            raise RuntimeError(f"HiGHS refused the type-flow rows: {status}")
