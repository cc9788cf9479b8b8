"""Feasibility decided: a proof that no plan exists before any search, and the words for "undecided".

The team-assignment bound (capreq.allocate._bounds._assignment) runs first, in a small share of the
time limit: when it has no solution no plan exists, and the call returns at once with the proof
(the agent type, its battery and the tasks that force it) and what the proof asks for. Otherwise its
bound joins the floor bound, and so does the type-flow LP's (capreq.allocate._bounds._flow).
A call that ends with neither a plan nor a proof says "undecided".
"""

from __future__ import annotations

import numpy as np

from capreq.allocate._bounds import assignment_bound, flow_bound
from capreq.allocate._problem import AllocationProblem
from capreq.allocate._solve_info import SolveInfo
from capreq.allocate._teams import Preprocessed
from capreq.status import SolverStatus

ASSIGNMENT_SHARE = 0.05  # of the time limit the assignment MILP may use
ASSIGNMENT_SECONDS = 5.0  # and at most this: its dual bound holds when it stops early

UNDECIDED = "undecided: no plan found within the time limit, and no proof that none exists"


def prove_or_bound(
    problem: AllocationProblem, pre: Preprocessed, time_limit_s: float, threads: int, info: SolveInfo
) -> str | None:
    """Run the assignment bound; the sentence proving infeasibility, or None (its bound is in `info`)."""
    seconds = min(ASSIGNMENT_SECONDS, ASSIGNMENT_SHARE * time_limit_s)
    found = assignment_bound(problem, pre, seconds, threads)
    if found is None:
        return None
    info.assignment_seconds = found.seconds
    if found.state == SolverStatus.INFEASIBLE:
        info.feasibility = "infeasible"
        info.diagnosis = found.diagnosis or None
        return found.proof
    if np.isfinite(found.bound):
        info.assignment_bound = found.bound
    flow = flow_bound(problem, pre, info.floor_makespan or 0.0, seconds, threads)
    if flow is not None:  # the type-flow LP: every leg charged, where the others charge half legs
        info.flow_bound, info.flow_seconds = flow.bound, flow.seconds
    return None


def undecided(state: SolverStatus, info: SolveInfo) -> str:
    """The message of a call that ran out of time with neither a plan nor a proof."""
    info.feasibility = "undecided"
    return f"{UNDECIDED} (solver state {state})"
