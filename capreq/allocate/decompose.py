"""capreq's default solve for C_d * energy + C_t * makespan: a makespan sweep, then exact windows.

1. The route relaxation swept over deadlines (capreq.allocate.sweep) splits the makespan range into
   intervals, each with a lower bound; intervals that cannot beat the incumbent are closed at once,
   and every relaxed route set is scheduled as a candidate plan.
2. The open intervals, lowest bound first, are solved exactly as windows: the tightened arc model
   with the window's deadline as horizon, t_u >= the window's low end, the route columns (so the arc
   flow is a sum of single-agent routes that fit the window) and the incumbent as a cutoff row.
The global bound is the least interval bound, so the gap is proved, not estimated.
"""

from __future__ import annotations

import dataclasses
import time
from collections import Counter

import numpy as np

from capreq.allocate.decode import Route, Schedule, schedule
from capreq.allocate.milp import Bounds, edges, make_bounds, set_start
from capreq.allocate.problem import AllocationProblem
from capreq.allocate.routes import add_route_columns, column_routes, enumerate_routes
from capreq.allocate.solvers import SolveOutcome, run
from capreq.allocate.strong_model import build_strong
from capreq.allocate.sweep import Interval, RouteRelaxation, makespan_floor, sweep
from capreq.allocate.teams import Preprocessed

Plan = tuple[list[Route], Schedule]
SWEEP_SHARE = 0.4  # of the time limit the sweep may use before windows start


def applicable(problem: AllocationProblem, pre: Preprocessed) -> bool:
    """The sweep needs both weights, per-agent energy and the full list of minimal teams."""
    return (problem.time_weight > 0 and problem.energy_weight > 0 and problem.energy_model == "agent"
            and bool(problem.travel_energy.any()) and pre.team_set and problem.n_tasks > 0)


def solve_decomposed(problem: AllocationProblem, pre: Preprocessed, start: Plan | None, solver: str,
                     threads: int, seconds: float, info: dict,
                     gap_rel: float = 1e-6) -> tuple[SolveOutcome, Plan | None] | None:
    """Sweep and windows; None when the problem does not suit them (the caller uses the arc model)."""
    if not applicable(problem, pre):
        return None
    began = time.perf_counter()
    incumbent = start[1].objective if start is not None else np.inf
    built = _relaxation(problem, pre, incumbent, threads, 0.1 * seconds)
    if built is None:
        info["decomposition"] = "skipped: too many routes"
        return None
    bounds, columns, relaxation = built
    floor = makespan_floor(problem, bounds)
    swept = sweep(relaxation, bounds.horizon, floor, incumbent, SWEEP_SHARE * seconds)
    found = _best_proposal(problem, swept.proposals, incumbent)
    info.update(route_columns=len(columns), sweep_steps=swept.steps, sweep_complete=swept.complete,
                sweep_seconds=time.perf_counter() - began, sweep_bound=_bound(swept.intervals, np.inf))
    best = min([p for p in (start, found) if p is not None], key=lambda p: p[1].objective, default=None)
    windows = 0
    while True:
        value = best[1].objective if best is not None else np.inf
        left = seconds - (time.perf_counter() - began)
        open_ = [iv for iv in swept.intervals if not iv.solved and iv.bound < value - gap_rel * abs(value)]
        if not open_ or left < 0.5:
            break
        window = min(open_, key=lambda iv: iv.bound)
        plan = _solve_window(problem, pre, window, best, solver, threads, left)
        windows += 1
        if plan is not None and (best is None or plan[1].objective < best[1].objective):
            best = found = plan
    value = best[1].objective if best is not None else np.inf
    bound = _bound(swept.intervals, value)
    info.update(windows=windows, decomposition_seconds=time.perf_counter() - began)
    return _outcome(value, bound, gap_rel, time.perf_counter() - began), found


def _relaxation(problem: AllocationProblem, pre: Preprocessed, incumbent: float, threads: int,
                seconds: float) -> tuple[Bounds, list, RouteRelaxation] | None:
    """Route columns and their relaxation, for a horizon shrunk by the relaxation's own least energy.

    The first horizon only knows the energy of the costliest single task; the relaxation at that
    horizon proves the least energy of any plan, which leaves (incumbent - C_d E) / C_t for the
    makespan and usually far fewer routes.
    """
    bounds = make_bounds(problem, pre, incumbent if np.isfinite(incumbent) else None)
    for again in (True, False):
        allowed = [set(edges(problem, pre, bounds, k)) for k in range(problem.n_types)]
        columns = enumerate_routes(problem, pre, bounds.horizon, bounds.earliest, bounds.tail, allowed)
        if columns is None:
            return None
        relaxation = RouteRelaxation(problem, pre, bounds, columns, threads)
        if not again or not np.isfinite(incumbent):
            break
        state, energy, _, _ = relaxation.solve(bounds.horizon, seconds)
        if not np.isfinite(energy) or state == "infeasible":
            break
        shrunk = make_bounds(problem, pre, incumbent, energy)
        if shrunk.horizon > 0.98 * bounds.horizon:
            break
        bounds = shrunk
    return bounds, columns, relaxation


def _bound(intervals: list[Interval], incumbent: float) -> float:
    """The least bound over the intervals (no plan beats it), capped by the incumbent."""
    return min([incumbent] + [iv.bound for iv in intervals])


def _outcome(value: float, bound: float, gap_rel: float, seconds: float) -> SolveOutcome:
    """A solver-neutral outcome of the whole decomposition."""
    if not np.isfinite(value):
        state = "infeasible" if bound == np.inf else "no_solution"
        return SolveOutcome(state, float("nan"), bound, seconds)
    if bound >= value - gap_rel * max(1.0, abs(value)):
        return SolveOutcome("optimal", value, value, seconds)
    return SolveOutcome("feasible", value, bound, seconds)


def _best_proposal(problem: AllocationProblem, proposals: list[list[Route]], incumbent: float) -> Plan | None:
    """The best relaxed route set that also schedules (no two agents wait on each other in a cycle)."""
    best: Plan | None = None
    for routes in proposals:
        try:
            plan = schedule(problem, routes)
        except ValueError:
            continue
        if plan.objective < min(incumbent, best[1].objective if best else np.inf):
            best = (routes, plan)
    return best


def _solve_window(problem: AllocationProblem, pre: Preprocessed, window: Interval, best: Plan | None,
                  solver: str, threads: int, seconds: float) -> Plan | None:
    """Solve plans with makespan in the window exactly; tighten its bound; return a better plan."""
    built = time.perf_counter()
    value = best[1].objective if best is not None else None
    deadline = window.high if problem.horizon_s is None else min(window.high, problem.horizon_s)
    narrow = dataclasses.replace(problem, horizon_s=deadline)
    bounds = make_bounds(narrow, pre, value, window.energy)
    window.solved = True
    if bounds.horizon < window.low:  # the window holds no plan that beats the incumbent
        window.bound = max(window.bound, value if value is not None else np.inf)
        return None
    m = build_strong(narrow, pre, bounds, agent_layer=False)
    u = problem.terminal
    m.t[u].lowBound = max(m.t[u].lowBound or 0.0, window.low)
    if not add_route_columns(narrow, pre, m, bounds.horizon, bounds.earliest, bounds.tail):
        window.solved = False
        return None
    if value is not None:
        m.lp += m.lp.objective <= value * (1 + 1e-9) + 1e-9, "cutoff_incumbent"
    warm = best is not None and window.low <= best[1].makespan <= bounds.horizon
    if warm:
        _start(problem, pre, m, best)
    outcome = run(m.lp, solver, seconds - (time.perf_counter() - built), threads, warm)
    window.bound = max(window.bound, _window_bound(outcome, value))
    if outcome.state not in ("optimal", "feasible"):
        return None
    routes = column_routes(problem, m)
    try:
        return routes, schedule(problem, routes)
    except ValueError:
        return None


def _window_bound(outcome: SolveOutcome, incumbent: float | None) -> float:
    """What a window solve proves: its optimum, the cutoff when nothing beats it, or the dual bound."""
    cap = incumbent if incumbent is not None else np.inf
    if outcome.state == "optimal":
        return min(outcome.objective, cap)
    if outcome.state == "infeasible":
        return cap
    return min(outcome.bound, cap) if np.isfinite(outcome.bound) else -np.inf


def _start(problem: AllocationProblem, pre: Preprocessed, m, plan: Plan) -> None:
    """The incumbent as MIP start, its routes on their columns."""
    routes, sched = plan
    set_start(problem, pre, m, routes, sched)
    count = Counter((k, tuple(path[1:-1])) for k, path in routes)
    for column, var in m.columns:
        var.setInitialValue(count.get((column.agent_type, column.tasks), 0))

