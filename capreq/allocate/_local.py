"""The plan search inside `solve_allocation`: its first pass, more rounds when no exact model fits.

A plan is kept only when it is admissible (the user's deadline and the energy limits hold), whatever
produced it.
"""

from __future__ import annotations

import time

import numpy as np

from capreq.allocate._plans import Route, Schedule, over_energy
from capreq.allocate._problem import TOL, AllocationProblem
from capreq.allocate._search import improve
from capreq.allocate._solve_info import SolveInfo
from capreq.allocate._teams import Preprocessed

SEARCH_ON_ROUNDS = 8  # rounds after the first pass at most (each from the best plan, with its own seed)


def local_search(
    problem: AllocationProblem,
    pre: Preprocessed,
    best: tuple[list[Route], Schedule] | None,
    deadline: float,
    seed: int,
    info: SolveInfo,
) -> tuple[list[Route], Schedule] | None:
    """The heuristic plan improved by ruin and recreate (capreq.allocate._search), when it is better."""
    began = time.perf_counter()
    found = improve(problem, pre, best[0] if best else [], deadline, np.random.default_rng([seed, 2]))
    found = admissible(problem, *found) if found is not None else None
    if found is not None and (best is None or found[1].objective < best[1].objective):
        best = found
    info.local_objective = best[1].objective if best else None
    info.local_seconds = time.perf_counter() - began
    return best


def search_on(
    problem: AllocationProblem,
    pre: Preprocessed,
    best: tuple[list[Route], Schedule] | None,
    deadline: float,
    seed: int,
    info: SolveInfo,
) -> tuple[list[Route], Schedule] | None:
    """More rounds of the plan search from the best plan (each its own seed) while they improve it."""
    began = time.perf_counter()
    rounds = 0
    for rounds in range(1, SEARCH_ON_ROUNDS + 1):
        if best is None or time.perf_counter() > deadline:
            break
        rng = np.random.default_rng([seed, 2, rounds])
        found = improve(problem, pre, best[0], deadline, rng)
        found = admissible(problem, *found) if found is not None else None
        if found is None or found[1].objective >= best[1].objective - 1e-9:
            break
        best = found
    info.search_rounds = rounds
    info.local_objective = best[1].objective if best else None
    info.local_seconds = (info.local_seconds or 0.0) + time.perf_counter() - began
    return best


def admissible(
    problem: AllocationProblem, routes: list[Route], plan: Schedule
) -> tuple[list[Route], Schedule] | None:
    """The plan if it keeps a user deadline and the energy limits, else None."""
    if problem.horizon_s is not None and plan.makespan > problem.horizon_s * (1 + TOL) + TOL:
        return None
    if problem.energy_model == "type":  # the greedy's per-type tally can run over: check the sum
        totals = np.zeros(problem.n_types)
        np.add.at(totals, plan.route_types, plan.agent_energy)
        if np.any(totals > problem.energy_limit * (1 + TOL) + TOL):
            return None
    elif over_energy(problem, plan):
        return None
    return routes, plan
