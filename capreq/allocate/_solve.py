"""solve_allocation: preprocess, plan search, the formulation's exact solve, then the better plan."""

from __future__ import annotations

import dataclasses
import os
import time
from typing import Any, Literal

import numpy as np

from capreq.allocate._bounds import floor_parts, make_bounds
from capreq.allocate._decompose import solve_strong
from capreq.allocate._diagnose import binding_limit
from capreq.allocate._exact import (
    BuildTimeout,
    add_subtour_cuts,
    build_arc,
    build_estimate,
    build_paper,
    calibrate,
    energy_lower_bound,
    milp_routes,
    model_arcs,
    note_build,
    set_start,
)
from capreq.allocate._feasibility import prove_or_bound, undecided
from capreq.allocate._local import admissible, local_search, search_on
from capreq.allocate._plans import Route, Schedule, over_energy, schedule
from capreq.allocate._problem import AllocationProblem, AllocationResult, relative_gap
from capreq.allocate._pulp import import_pulp
from capreq.allocate._search import heuristic_plan, solo_types
from capreq.allocate._solve_info import SolveInfo
from capreq.allocate._solvers import SOLVERS, SolveOutcome, run
from capreq.allocate._teams import Preprocessed, preprocess
from capreq.status import SolverStatus

Formulation = Literal["strong", "arc", "paper"]
FORMULATIONS: tuple[Formulation, ...] = ("strong", "arc", "paper")
DEFAULT_FORMULATION: Formulation = "strong"
HEURISTIC_SHARE = 0.1  # of the time limit the greedy and annealing may use (small plans stop earlier)
LOCAL_SHARE = 0.7  # one agent per task: the plan search runs until this share of the limit has passed
TEAM_LOCAL_SHARE = 0.3  # synchronised teams: the exact side proves more there, so the search stops sooner
SEARCH_ON_SHARE = 0.85  # without an exact model the plan search may run until this share of the limit
DIAGNOSIS_SHARE = 0.05  # naming the binding limit of an infeasible problem may run this far past the limit


def solve_allocation(
    problem: AllocationProblem,
    *,
    solver: str = "highs",
    time_limit_s: float = 60.0,
    formulation: Formulation = DEFAULT_FORMULATION,
    threads: int | None = None,
    warm_start: bool | None = None,
    heuristic_seconds: float | None = None,
    seed: int = 0,
) -> AllocationResult:
    """Teams, routes and schedule for `problem`; never raises on a time limit (heuristic fallback).

    A seeded heuristic plan comes first (greedy insertion, then annealing on the task order); the
    MILP of the chosen formulation then improves on it or proves it optimal. The better plan is
    returned (a tie goes to the heuristic); when the time limit stops the MILP, the result is the
    best plan found with status FEASIBLE and the best proved bound.

    Parameters
    ----------
    problem : AllocationProblem
        The fleet, tasks, learned requirements, times and energies.
    solver : {"highs", "cbc"}, default "highs"
        The MILP solver (see `available_solvers`).
    time_limit_s : float, default 60.0
        Wall-clock budget of the solve, heuristic included (each MILP still gets at least 1 s).
    formulation : {"strong", "arc", "paper"}, default "strong"
        "strong": capreq's makespan sweep with exact windows (capreq.allocate._decompose) where it
        applies, else the tightened arc model; "arc": that tightened arc model alone (one MILP
        started from the heuristic plan); "paper": the paper's model with only the corrections (the
        baseline).
    threads : int, optional
        Solver threads (default: at most 2). HiGHS keeps the first count a process used.
    warm_start : bool, optional
        Start the MILP from the heuristic plan (default: yes, except for "paper").
    heuristic_seconds : float, optional
        Time guard of the heuristic (default: a tenth of `time_limit_s`); the plan search after it
        runs until 70 % (one agent per task) or 30 % (teams) of `time_limit_s` has passed at most.
    seed : int, default 0
        Seed of the heuristic's and the sweep's random choices: the same seed gives the same plan.

    Returns
    -------
    AllocationResult
        The plan (status OPTIMAL or FEASIBLE), or none (INFEASIBLE, NO_SOLUTION) with the reason in
        `message`; `info` (a `SolveInfo`) holds the diagnostics of the solve.

    Raises
    ------
    InfeasibleError
        Before solving, when a task has no valid team within the fleet, the team cap and the
        energy limits; the message names the task and what it falls short on.
    ValueError
        For an unknown `solver` or `formulation`.

    Examples
    --------
    One agent type and one task 10 m from the depot that needs two agents (nodes: task, s, u):

    >>> import numpy as np
    >>> from capreq.allocate import AllocationProblem
    >>> legs = np.array([[[0.0, 10.0, 10.0], [10.0, 0.0, 0.0], [10.0, 0.0, 0.0]]])
    >>> problem = AllocationProblem([[1.0]], [[2.0]], [3], legs, [[5.0]], legs, [100.0])
    >>> result = solve_allocation(problem, time_limit_s=5)
    >>> result.status, result.teams.tolist(), result.to_dict()["routes"]
    (<SolverStatus.OPTIMAL: 'optimal'>, [[2]], [[0, [1, 0, 2]], [0, [1, 0, 2]]])
    >>> result.energy, result.makespan, result.objective  # 2 agents x 20 m; 10 s + 5 s + 10 s
    (40.0, 25.0, 65.0)

    With a single agent the task cannot be served:

    >>> import dataclasses
    >>> solve_allocation(dataclasses.replace(problem, fleet=[1]))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    capreq.errors.InfeasibleError: task 'task0': ... falls short on capability0 (needs 2, best team reaches 1)
    """
    if solver not in SOLVERS:
        raise ValueError(f"unknown solver {solver!r}; choose from {SOLVERS}")
    if formulation not in FORMULATIONS:
        raise ValueError(f"unknown formulation {formulation!r}; choose from {FORMULATIONS}")
    import_pulp()  # a one-time import (cvxpy first, see capreq.allocate._pulp), kept out of solve_seconds
    began = time.perf_counter()
    threads = threads or min(2, os.cpu_count() or 1)
    warm = (formulation != "paper") if warm_start is None else warm_start
    pre = preprocess(problem)
    preprocess_seconds = time.perf_counter() - began
    info = SolveInfo(preprocess_seconds=preprocess_seconds, threads=threads)
    calibrate(info)
    # the floor needs no plan: computed before the search, whose deadline then covers what follows it
    floor_energy, floor_makespan = floor_parts(problem, pre)
    floor_bound = problem.energy_weight * floor_energy + problem.time_weight * floor_makespan
    info.floor_energy, info.floor_makespan, info.floor_bound = floor_energy, floor_makespan, floor_bound
    proof = prove_or_bound(problem, pre, time_limit_s, threads, info)
    if proof is not None:  # no plan exists: say why at once instead of searching for one
        seconds = time.perf_counter() - began
        return _empty(
            problem,
            SolverStatus.INFEASIBLE,
            np.inf,
            seconds,
            proof,
            formulation=formulation,
            solver=solver,
            info=info,
        )
    budget = heuristic_seconds if heuristic_seconds is not None else HEURISTIC_SHARE * time_limit_s
    heur = heuristic_plan(problem, pre, seconds=budget, rng=np.random.default_rng(seed))
    if heur is None:  # tight batteries: keep drawing orders until the plan search's share is spent
        more = TEAM_LOCAL_SHARE * time_limit_s - (time.perf_counter() - began)
        heur = heuristic_plan(problem, pre, seconds=more, rng=np.random.default_rng([seed, 3]))
    best = admissible(problem, heur.routes, heur.plan) if heur is not None else None
    info.heuristic_objective = best[1].objective if best else None
    info.heuristic_seconds = time.perf_counter() - began - preprocess_seconds
    share = LOCAL_SHARE if solo_types(problem, pre) is not None else TEAM_LOCAL_SHARE
    best = local_search(problem, pre, best, began + share * time_limit_s, seed, info)
    incumbent = best[1].objective if best else None
    if not _fits(problem, pre, began, time_limit_s, info):  # no exact model: the search gets the time
        best = search_on(problem, pre, best, began + SEARCH_ON_SHARE * time_limit_s, seed, info)
        outcome = SolveOutcome(SolverStatus.NO_SOLUTION, float("nan"), floor_bound, 0.0)
        return _result(problem, solver, formulation, outcome, None, best, began, info, time_limit_s)
    if formulation == "strong":
        swept = solve_strong(
            problem,
            pre,
            best,
            solver,
            threads,
            _left(began, time_limit_s),
            info,
            rng=np.random.default_rng([seed, 1]),
        )
        if swept is not None:
            return _result(problem, solver, formulation, *swept, best, began, info, time_limit_s)
    if not _fits(problem, pre, began, time_limit_s, info):  # the sweep did not apply: as above
        best = search_on(problem, pre, best, began + SEARCH_ON_SHARE * time_limit_s, seed, info)
        outcome = SolveOutcome(SolverStatus.NO_SOLUTION, float("nan"), float("nan"), 0.0)
        return _result(problem, solver, formulation, outcome, None, best, began, info, time_limit_s)
    agent_layer = formulation == "paper" and problem.energy_model == "agent"
    outcome, milp_plan = _solve_once(
        problem,
        pre,
        formulation,
        solver,
        incumbent,
        best,
        warm,
        agent_layer,
        threads,
        _left(began, time_limit_s),
        info,
    )
    if (
        formulation != "paper"
        and problem.energy_model == "agent"
        and milp_plan is not None
        and over_energy(problem, milp_plan[1])
    ):
        info.agent_layer = True  # the relaxed per-agent energy was not enough: solve exactly
        outcome, milp_plan = _solve_once(
            problem,
            pre,
            formulation,
            solver,
            incumbent,
            best,
            True,
            True,
            threads,
            _left(began, time_limit_s),
            info,
        )
    return _result(problem, solver, formulation, outcome, milp_plan, best, began, info, time_limit_s)


def _fits(problem: AllocationProblem, pre: Preprocessed, began: float, limit: float, info: SolveInfo) -> bool:
    """Is there time left to build an exact model at all (else the plan stands, with the floor bound)?"""
    arcs = model_arcs(pre)
    needed = build_estimate(pre, info)
    left = limit - (time.perf_counter() - began)
    if needed <= 0.5 * left:
        return True
    info.exact = f"skipped: building {arcs} arcs takes about {needed:.0f} s, {left:.0f} s left"
    return False


def _left(began: float, limit: float) -> float:
    """Seconds of the time limit still available (at least one)."""
    return max(1.0, limit - (time.perf_counter() - began))


def _solve_once(
    problem: AllocationProblem,
    pre: Preprocessed,
    formulation: str,
    solver: str,
    incumbent: float | None,
    start: tuple[list[Route], Schedule] | None,
    warm: bool,
    agent_layer: bool,
    threads: int,
    seconds: float,
    info: SolveInfo,
) -> tuple[SolveOutcome, tuple[list[Route], Schedule] | None]:
    """Build one model, run it, decode its flow into routes (None when the solver found nothing)."""
    built = time.perf_counter()
    if formulation == "paper":
        m = build_paper(problem, agent_layer)
    else:
        energy_lb = energy_lower_bound(problem, pre, solver, threads, seconds, info)
        left = seconds - (time.perf_counter() - built)
        if build_estimate(pre, info) > 0.5 * left:
            info.exact = "skipped: the arc model would take longer to build than the time left"
            return SolveOutcome(SolverStatus.NO_SOLUTION, float("nan"), float("nan"), 0.0), None
        building = time.perf_counter()
        try:  # the build may take half of the time left, however the machine's speed changes meanwhile
            bounds = make_bounds(problem, pre, incumbent, energy_lb)
            m = build_arc(problem, pre, bounds, agent_layer, building + 0.5 * left)
        except BuildTimeout:
            note_build(pre, time.perf_counter() - building, info)
            info.exact = "stopped: the arc model took longer to build than half of the time left"
            return SolveOutcome(SolverStatus.NO_SOLUTION, float("nan"), float("nan"), 0.0), None
        note_build(pre, time.perf_counter() - building, info)
        cuts = add_subtour_cuts(problem, m, threads, min(0.15 * seconds, 10.0))
        info.subtour_cuts, info.cut_rounds, info.root_lp_bound = cuts.added, cuts.rounds, cuts.root_lp_bound
    if warm and start is not None:
        set_start(problem, pre, m, *start)
    build_seconds = time.perf_counter() - built
    info.build_seconds = build_seconds
    info.variables, info.constraints = len(m.lp.variables()), len(m.lp.constraints())
    outcome = run(m.lp, solver, seconds - build_seconds, threads, warm and start is not None)
    info.milp_state, info.milp_seconds = outcome.state, outcome.seconds
    if not outcome.state.has_solution:
        return outcome, None
    routes = milp_routes(problem, m)
    try:
        return outcome, (routes, schedule(problem, routes))
    except ValueError as exc:  # a cyclic flow should be impossible; keep the heuristic plan then
        info.decode_error = str(exc)
        return outcome, None


def _result(
    problem: AllocationProblem,
    solver: str,
    formulation: str,
    outcome: SolveOutcome,
    milp_plan: tuple[list[Route], Schedule] | None,
    heuristic: tuple | None,
    began: float,
    info: SolveInfo,
    time_limit: float,
) -> AllocationResult:
    """Pick the better plan, name the status and the gap."""
    base: dict[str, Any] = {"formulation": formulation, "solver": solver, "info": info}
    if milp_plan is not None and problem.energy_model == "agent" and over_energy(problem, milp_plan[1]):
        milp_plan = None  # cannot happen with the agent layer; never return an over-budget plan
    candidates = [(p, "milp") for p in [milp_plan] if p is not None] + [
        (p, "heuristic") for p in [heuristic] if p is not None
    ]
    if not candidates:
        seconds = time.perf_counter() - began
        if outcome.state != SolverStatus.INFEASIBLE:
            outcome = dataclasses.replace(outcome, bound=_floor_or(outcome.bound, problem, info))
        if outcome.state == SolverStatus.INFEASIBLE:
            info.feasibility = "infeasible"
            message = binding_limit(problem, began + (1 + DIAGNOSIS_SHARE) * time_limit)
            seconds = time.perf_counter() - began
            return _empty(problem, SolverStatus.INFEASIBLE, outcome.bound, seconds, message, **base)
        return _empty(
            problem, SolverStatus.NO_SOLUTION, outcome.bound, seconds, undecided(outcome.state, info), **base
        )
    info.feasibility = "feasible"
    # a tie goes to the heuristic: the solver then only confirmed (or restated) its plan
    (routes, plan), source = min(candidates, key=lambda c: (round(c[0][1].objective, 9), c[1] == "milp"))
    floor = _floor(problem, info)
    bound = max(outcome.bound, floor) if np.isfinite(outcome.bound) else floor
    proved = outcome.state == SolverStatus.OPTIMAL and plan.objective <= outcome.objective + 1e-6 * max(
        1, abs(outcome.objective)
    )
    status = SolverStatus.OPTIMAL if proved else SolverStatus.FEASIBLE
    if proved:
        bound = min(outcome.objective, plan.objective) if not np.isfinite(outcome.bound) else bound
    message = "" if source == "milp" else f"heuristic plan (solver state {outcome.state})"
    return AllocationResult(
        status,
        plan.objective,
        bound,
        relative_gap(plan.objective, bound),
        time.perf_counter() - began,
        plan.teams,
        routes,
        plan.start_times,
        plan.makespan,
        plan.energy,
        source=source,
        message=message,
        **base,
    )


def _floor(problem: AllocationProblem, info: SolveInfo) -> float:
    """The always-finite floor bound, raised by the energy-only solve's energy when that ran."""
    floor_energy = info.floor_energy if info.floor_energy is not None else 0.0
    floor_makespan = info.floor_makespan if info.floor_makespan is not None else 0.0
    energy = max(floor_energy, info.energy_lower_bound or 0.0)
    floor = problem.energy_weight * energy + problem.time_weight * floor_makespan
    return max(floor, info.assignment_bound or -np.inf, info.flow_bound or -np.inf)


def _floor_or(bound: float, problem: AllocationProblem, info: SolveInfo) -> float:
    """A finite bound: the solver's when finite (and higher), else the floor."""
    floor = _floor(problem, info)
    return max(bound, floor) if np.isfinite(bound) else floor


def _empty(
    problem: AllocationProblem, status: SolverStatus, bound: float, seconds: float, message: str, **base: Any
) -> AllocationResult:
    """A result without a plan."""
    return AllocationResult(
        status,
        float("nan"),
        bound,
        float("nan"),
        seconds,
        np.zeros((problem.n_types, problem.n_tasks), dtype=np.int64),
        [],
        np.full(problem.n_tasks, np.nan),
        float("nan"),
        message=message,
        **base,
    )
