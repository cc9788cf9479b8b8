"""A proved lower bound on any plan's energy: the tightened arc model solved for energy alone, briefly."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from capreq.allocate._bounds import make_bounds
from capreq.allocate._exact._arc import build_arc
from capreq.allocate._exact._clock import BuildTimeout, build_estimate, note_build
from capreq.allocate._exact._cuts import add_subtour_cuts
from capreq.allocate._problem import AllocationProblem
from capreq.allocate._solve_info import SolveInfo
from capreq.allocate._solvers import run
from capreq.allocate._teams import Preprocessed
from capreq.status import SolverStatus

TRANSFER_SHARE = 0.25  # a build that took more than this share of the time given is not solved: PuLP
# hands the model to the solver row by row again, which takes about as long as the build


def energy_lower_bound(
    problem: AllocationProblem, pre: Preprocessed, solver: str, threads: int, seconds: float, info: SolveInfo
) -> float | None:
    """A proved lower bound on any plan's energy: the arc model solved for energy alone, briefly.

    Any plan's energy is at least the energy-only optimum, so the objective bound C_d E + C_t t_u
    leaves at most (incumbent - C_d E_lb) / C_t for t_u: a much shorter horizon, hence smaller
    big-Ms and fewer edges, than the single-task energy floor gives.
    """
    if problem.time_weight <= 0 or problem.energy_weight <= 0 or not problem.travel_energy.any():
        return None  # nothing to gain (and an all-zero energy objective is an empty expression)
    if info.energy_lower_bound is not None:  # the agent-layer re-solve reuses the first solve's bound
        return info.energy_lower_bound
    began = time.perf_counter()
    if build_estimate(pre, info) > 0.5 * seconds:
        info.energy_bound = "skipped: the model would take too long to build"
        return None
    energy_only = dataclasses.replace(problem, time_weight=0.0)
    try:  # the build may take half of the time given, however the machine's speed changes meanwhile
        m = build_arc(energy_only, pre, make_bounds(energy_only, pre, None), False, began + 0.5 * seconds)
    except BuildTimeout:
        note_build(pre, time.perf_counter() - began, info)  # a lower bound on the rate: later builds see it
        info.energy_bound = "stopped: the model took longer to build than half of its time"
        info.energy_bound_seconds = time.perf_counter() - began
        return None
    note_build(pre, time.perf_counter() - began, info)
    if time.perf_counter() - began > TRANSFER_SHARE * seconds:  # handing it to the solver costs a build
        info.energy_bound = "stopped: no time left to hand the built model to the solver"
        info.energy_bound_seconds = time.perf_counter() - began
        return None
    # a fifth of the time: at a tenth, 20-task fleets' energy solves stopped just before their root
    # bound (0 instead of ~480), and the makespan sweep built on it lost half its reach
    budget = min(0.2 * seconds, 6.0)
    add_subtour_cuts(energy_only, m, threads, 0.3 * budget)
    outcome = run(m.lp, solver, max(1.0, budget - (time.perf_counter() - began)), threads, warm=False)
    info.energy_bound_seconds = time.perf_counter() - began
    bound = (
        outcome.bound
        if np.isfinite(outcome.bound)
        else (outcome.objective if outcome.state == SolverStatus.OPTIMAL else float("nan"))
    )
    if not np.isfinite(bound):
        return None
    # the objective was C_d * energy; the margin covers the solver's relative gap tolerance
    energy = float(bound) / problem.energy_weight * (1 - 2e-6)
    info.energy_lower_bound = energy
    return energy
