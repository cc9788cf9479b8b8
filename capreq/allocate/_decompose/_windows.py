"""Exact windows: plans whose makespan lies in one interval of the sweep, solved by the arc model.

A window is the tightened arc model with the interval's high end as horizon, t_u >= its low end, the
route columns (so the arc flow is a sum of single-agent routes that fit the window) and the incumbent
as a cutoff row. Solving it proves the interval's bound, or finds a better plan in it.
"""

from __future__ import annotations

import dataclasses
import time
from collections import Counter

import numpy as np

from capreq.allocate._bounds import make_bounds
from capreq.allocate._decompose._columns import add_route_columns
from capreq.allocate._decompose._makespan_sweep import Interval
from capreq.allocate._exact import BuildTimeout, Milp, add_subtour_cuts, build_arc, milp_routes, set_start
from capreq.allocate._plans import Route, Schedule, over_energy, schedule
from capreq.allocate._problem import AllocationProblem
from capreq.allocate._solvers import SolveOutcome, run
from capreq.allocate._teams import Preprocessed
from capreq.status import SolverStatus

Plan = tuple[list[Route], Schedule]


def solve_windows(
    problem: AllocationProblem,
    pre: Preprocessed,
    intervals: list[Interval],
    above: Interval | None,
    best: Plan | None,
    solver: str,
    threads: int,
    ends: float,
    gap_rel: float,
) -> tuple[Plan | None, Plan | None, int]:
    """Solve open intervals as windows until none is open or time is up: (best, better found, count)."""
    found, count = None, 0
    while True:
        value = best[1].objective if best is not None else np.inf
        left = ends - time.perf_counter()
        open_ = [iv for iv in intervals if not iv.solved and iv.bound < value - gap_rel * abs(value)]
        if not open_ or left < 0.5:
            return best, found, count
        # every window once before any again; lowest bound first, the unlisted top range (an arc-only
        # window, the hardest) last. A first try gets half the time left, a second try all of it.
        window = min(open_, key=lambda iv: (iv.tries, iv is above, iv.bound))
        cap = left if window.tries else min(left, max(10.0, 0.5 * left))
        plan = _solve_window(problem, pre, window, best, solver, threads, cap)
        count += 1
        if plan is not None and (best is None or plan[1].objective < best[1].objective):
            best = found = plan


def _solve_window(
    problem: AllocationProblem,
    pre: Preprocessed,
    window: Interval,
    best: Plan | None,
    solver: str,
    threads: int,
    seconds: float,
) -> Plan | None:
    """Solve plans with makespan in the window exactly; tighten its bound; return a better plan."""
    built = time.perf_counter()
    value = best[1].objective if best is not None else None
    deadline = window.high if problem.horizon_s is None else min(window.high, problem.horizon_s)
    narrow = dataclasses.replace(problem, horizon_s=deadline)
    bounds = make_bounds(narrow, pre, value, window.energy)
    window.tries += 1
    if bounds.horizon < window.low:  # the window holds no plan that beats the incumbent
        window.bound = max(window.bound, value if value is not None else np.inf)
        window.solved = True
        return None
    try:  # a window's build may take half of its time
        m = build_arc(narrow, pre, bounds, False, built + 0.5 * seconds)
    except BuildTimeout:
        return None
    u = problem.terminal
    m.t[u].lowBound = max(m.t[u].lowBound or 0.0, window.low)
    if not add_route_columns(narrow, pre, m, bounds.horizon, bounds.earliest, bounds.tail):
        add_subtour_cuts(narrow, m, threads, min(0.15 * seconds, 10.0))  # the arc window alone
    if value is not None:
        m.lp += m.lp.objective <= value * (1 + 1e-9) + 1e-9, "cutoff_incumbent"
    warm = best is not None and window.low <= best[1].makespan <= bounds.horizon
    if warm and best is not None:  # warm implies best
        _start(problem, pre, m, best)
    outcome = run(m.lp, solver, seconds - (time.perf_counter() - built), threads, warm)
    window.bound = max(window.bound, _window_bound(outcome, value))
    window.solved = outcome.state in (SolverStatus.OPTIMAL, SolverStatus.INFEASIBLE)
    if not outcome.state.has_solution:
        return None
    routes = milp_routes(problem, m)  # the arc-only window decodes its flow
    try:
        plan = schedule(problem, routes)
    except ValueError:
        return None
    return None if over_energy(problem, plan) else (routes, plan)


def _window_bound(outcome: SolveOutcome, incumbent: float | None) -> float:
    """What a window solve proves: its optimum, the cutoff when nothing beats it, or the dual bound."""
    cap = incumbent if incumbent is not None else np.inf
    if outcome.state == SolverStatus.OPTIMAL:
        return min(outcome.objective, cap)
    if outcome.state == SolverStatus.INFEASIBLE:
        return cap
    return min(outcome.bound, cap) if np.isfinite(outcome.bound) else -np.inf


def _start(problem: AllocationProblem, pre: Preprocessed, m: Milp, plan: Plan) -> None:
    """The incumbent as MIP start, its routes on their columns."""
    routes, sched = plan
    set_start(problem, pre, m, routes, sched)
    count = Counter((k, tuple(path[1:-1])) for k, path in routes)
    for column, var in m.columns:
        var.setInitialValue(count.get((column.agent_type, column.tasks), 0))
