"""The "strong" formulation, capreq's default for C_d * energy + C_t * makespan: sweep, then windows.

1. The route relaxation (its routes grown by labelling, _route_labelling) swept over deadlines
   (_makespan_sweep) splits the makespan range into intervals, each with a lower bound; the lowest
   are refined by the integer relaxation, intervals that cannot beat the incumbent are closed at once,
   and every integer route set is scheduled, as it is and repaired (_repair), as a candidate plan.
2. The open intervals, lowest bound first, are solved exactly as windows (_windows): the tightened
   arc model with the window's deadline as horizon, t_u >= the window's low end, the route columns
   (so the arc flow is a sum of single-agent routes that fit the window) and the incumbent as a
   cutoff row.
The global bound is the least interval bound, so the gap is proved, not estimated. Where the sweep
does not apply (`applicable`), the caller solves the arc model instead.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from capreq.allocate._bounds import Bounds, make_bounds, makespan_floor
from capreq.allocate._decompose._columns import RouteColumn
from capreq.allocate._decompose._makespan_sweep import Interval, RouteRelaxation, refine, sweep
from capreq.allocate._decompose._repair import repair
from capreq.allocate._decompose._route_labelling import dominant_routes, dominant_routes_within
from capreq.allocate._decompose._windows import Plan, solve_windows
from capreq.allocate._exact import edges, energy_lower_bound
from capreq.allocate._plans import Route, schedule
from capreq.allocate._problem import AllocationProblem
from capreq.allocate._solve_info import SolveInfo
from capreq.allocate._solvers import SolveOutcome
from capreq.allocate._teams import Preprocessed
from capreq.status import SolverStatus

SWEEP_SHARE = 0.4  # of the time limit the sweep may use before windows start
STRIDE = 1e-3  # sweep steps at least this share of the incumbent (as makespan) below each fit
RELAXATION_LABELS = 1_500_000  # labels the relaxation's route listing may grow before a shorter horizon
FIRST_LABELS = 100_000  # the same before the energy bound has shrunk the horizon: fail fast
LABEL_SHARE = 0.25  # of the time limit the route listing may take before the arc model takes over
LOWEST_SHARE = 0.2  # the sweep starts no lower than this share of the way from the floor to the horizon


def applicable(problem: AllocationProblem, pre: Preprocessed) -> bool:
    """The sweep needs both weights, per-agent energy and the full list of minimal teams."""
    return (
        problem.time_weight > 0
        and problem.energy_weight > 0
        and problem.energy_model == "agent"
        and bool(problem.travel_energy.any())
        and pre.team_set
        and problem.n_tasks > 0
    )


def solve_strong(
    problem: AllocationProblem,
    pre: Preprocessed,
    start: Plan | None,
    solver: str,
    threads: int,
    seconds: float,
    info: SolveInfo,
    rng: np.random.Generator,
    gap_rel: float = 1e-6,
) -> tuple[SolveOutcome, Plan | None] | None:
    """Sweep and windows; None when the problem does not suit them (the caller uses the arc model)."""
    if not applicable(problem, pre):
        return None
    began = time.perf_counter()
    incumbent = start[1].objective if start is not None else np.inf
    built = _relaxation(
        problem, pre, incumbent, solver, threads, 0.1 * seconds, info, began + LABEL_SHARE * seconds
    )
    info.labelling_seconds = time.perf_counter() - began
    if built is None:
        info.decomposition = "skipped: too many routes to list in time"
        return None
    bounds, columns = built.bounds, built.columns
    floor = makespan_floor(problem, bounds)
    stride = STRIDE * incumbent / problem.time_weight if np.isfinite(incumbent) else 0.0
    swept = sweep(built.relaxation, bounds.horizon, floor, incumbent, SWEEP_SHARE * seconds, stride)
    if built.above is not None:
        swept.intervals.append(built.above)
    left = SWEEP_SHARE * seconds - (time.perf_counter() - began)
    swept.proposals += refine(built.relaxation, swept.intervals, incumbent, left)
    found = _best_proposal(problem, swept.proposals, incumbent, rng)
    info.route_columns, info.sweep_steps, info.sweep_complete = len(columns), swept.steps, swept.complete
    info.sweep_seconds = time.perf_counter() - began
    info.sweep_bound = _bound(swept.intervals, np.inf)
    best = min([p for p in (start, found) if p is not None], key=lambda p: p[1].objective, default=None)
    ends = began + seconds
    best, improved, windows = solve_windows(
        problem, pre, swept.intervals, built.above, best, solver, threads, ends, gap_rel
    )
    found = improved or found
    value = best[1].objective if best is not None else np.inf
    outcome = _outcome(value, _bound(swept.intervals, value), gap_rel, time.perf_counter() - began)
    info.windows, info.decomposition_seconds, info.milp_state = windows, outcome.seconds, outcome.state
    return outcome, found


@dataclass
class Relaxed:
    """The relaxation to sweep, the horizon it covers, and the bound above that horizon."""

    bounds: Bounds
    columns: list[RouteColumn]
    relaxation: RouteRelaxation
    above: Interval | None  # makespans beyond the swept horizon, bounded by the least energy alone


def _relaxation(
    problem: AllocationProblem,
    pre: Preprocessed,
    incumbent: float,
    solver: str,
    threads: int,
    seconds: float,
    info: SolveInfo,
    deadline: float = math.inf,
) -> Relaxed | None:
    """Route columns and their relaxation over the longest horizon whose routes can be listed.

    The first horizon only knows the energy of the costliest single task. The relaxation at that
    horizon (or, when it holds too many routes, a brief energy-only solve of the arc model) proves a
    least energy E of any plan, which leaves (incumbent - C_d E) / C_t for the makespan. When even
    that horizon holds too many labels, the labelling lowers its horizon until they fit; the sweep
    starts there and the makespans above it are bounded by C_d E + C_t * (where the sweep starts).
    """
    bounds = make_bounds(problem, pre, incumbent if np.isfinite(incumbent) else None)
    columns = _columns(problem, pre, bounds, FIRST_LABELS, deadline)
    if not np.isfinite(incumbent):
        if columns is None:
            return None
        return Relaxed(bounds, columns, RouteRelaxation(problem, pre, bounds, columns, threads), None)
    if columns is not None:
        relaxation = RouteRelaxation(problem, pre, bounds, columns, threads)
        state, least, _, _ = relaxation.solve(bounds.horizon, seconds)
        if (
            state == SolverStatus.INFEASIBLE
            or not np.isfinite(least)
            or make_bounds(problem, pre, incumbent, least).horizon >= 0.98 * bounds.horizon
        ):
            return Relaxed(bounds, columns, relaxation, None)
    else:
        if time.perf_counter() > deadline:
            return None
        left = deadline - time.perf_counter()  # the energy-only model is built only if it fits this
        least = energy_lower_bound(problem, pre, solver, threads, left, info) or 0.0
    if time.perf_counter() > deadline:
        return None
    return _shrunk(problem, pre, incumbent, least, threads, deadline)


def _shrunk(
    problem: AllocationProblem,
    pre: Preprocessed,
    incumbent: float,
    least: float,
    threads: int,
    deadline: float,
) -> Relaxed | None:
    """The relaxation over the horizon a least energy leaves, or the longest part of it whose labels fit.

    When the labels do not fit, the labelling lowers its own horizon in the same pass; the sweep
    starts there, and the makespans above are bounded by C_d * least + C_t * (where it starts).
    """
    bounds = make_bounds(problem, pre, incumbent, least)
    full, floor = bounds.horizon, makespan_floor(problem, bounds)
    allowed = [set(edges(problem, pre, bounds, k)) for k in range(problem.n_types)]
    found = dominant_routes_within(
        problem,
        pre,
        full,
        bounds.earliest,
        bounds.tail,
        allowed,
        RELAXATION_LABELS,
        lowest=floor + LOWEST_SHARE * (full - floor),
        deadline=deadline,
    )
    if found is None:
        return None
    columns, horizon = found
    above = None
    if horizon < full:
        bounds = make_bounds(dataclasses.replace(problem, horizon_s=horizon), pre, incumbent, least)
        above = Interval(
            bounds.horizon, full, problem.energy_weight * least + problem.time_weight * bounds.horizon, least
        )
    return Relaxed(bounds, columns, RouteRelaxation(problem, pre, bounds, columns, threads), above)


def _columns(
    problem: AllocationProblem, pre: Preprocessed, bounds: Bounds, limit: int, deadline: float
) -> list[RouteColumn] | None:
    """The routes within the bounds' horizon, orders that another order of the same tasks beats dropped."""
    allowed = [set(edges(problem, pre, bounds, k)) for k in range(problem.n_types)]
    return dominant_routes(
        problem, pre, bounds.horizon, bounds.earliest, bounds.tail, allowed, limit=limit, deadline=deadline
    )


def _bound(intervals: list[Interval], incumbent: float) -> float:
    """The least bound over the intervals (no plan beats it), capped by the incumbent."""
    return min([incumbent] + [iv.bound for iv in intervals])


def _outcome(value: float, bound: float, gap_rel: float, seconds: float) -> SolveOutcome:
    """A solver-neutral outcome of the whole decomposition."""
    if not np.isfinite(value):
        state = SolverStatus.INFEASIBLE if bound == np.inf else SolverStatus.NO_SOLUTION
        return SolveOutcome(state, float("nan"), bound, seconds)
    if bound >= value - gap_rel * max(1.0, abs(value)):
        return SolveOutcome(SolverStatus.OPTIMAL, value, value, seconds)
    return SolveOutcome(SolverStatus.FEASIBLE, value, bound, seconds)


def _best_proposal(
    problem: AllocationProblem, proposals: list[list[Route]], incumbent: float, rng: np.random.Generator
) -> Plan | None:
    """The best plan from the relaxed route sets: as they are if they schedule, and repaired."""
    best: Plan | None = None
    for routes in proposals:
        candidates = [repair(problem, routes, rng)]
        with contextlib.suppress(ValueError):  # ValueError: two agents would wait on each other
            candidates.append((routes, schedule(problem, routes)))
        for plan in candidates:
            if plan is not None and plan[1].objective < min(incumbent, best[1].objective if best else np.inf):
                best = plan
    return best
