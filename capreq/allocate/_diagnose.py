"""Why an allocation is infeasible: which energy limit or deadline binds, probed within a deadline."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from capreq.allocate._exact import build_paper
from capreq.allocate._problem import AllocationProblem
from capreq.allocate._search import heuristic_plan
from capreq.allocate._solvers import run
from capreq.allocate._teams import preprocess
from capreq.errors import InfeasibleError

PROBE_SECONDS = 5.0  # one probe's MILP at most
LEAST_PROBE_SECONDS = 0.5  # a probe with less time left is not started


class _OutOfTime(Exception):
    """The diagnosis's deadline passed before a probe could run."""


def _plan_exists(problem: AllocationProblem, deadline: float) -> bool:
    """A quick existence test: the heuristic, then a short MILP without fallback."""
    try:
        pre = preprocess(problem)
    except InfeasibleError:
        return False
    if deadline - time.perf_counter() < LEAST_PROBE_SECONDS:
        raise _OutOfTime
    # a probe, not a search: the seed orders and a few moves
    heur = heuristic_plan(problem, pre, seconds=0.3, max_evaluations=10 * problem.n_tasks)
    if heur is not None and (problem.horizon_s is None or heur.plan.makespan <= problem.horizon_s * 1.000001):
        return True
    left = deadline - time.perf_counter()
    if left < LEAST_PROBE_SECONDS:
        raise _OutOfTime
    m = build_paper(problem, agent_layer=problem.energy_model == "agent")
    return run(m.lp, "cbc", min(PROBE_SECONDS, left), 1, warm=False).state.has_solution  # a quick probe


def binding_limit(problem: AllocationProblem, deadline: float = math.inf) -> str:
    """A sentence naming the limit whose removal makes the problem feasible.

    The probes stop at `deadline` (a `time.perf_counter()` value): the sentence then says which
    limits it could not test in time.
    """
    roomy = np.full(problem.n_types, float(problem.travel_energy.sum() + 1.0))
    no_energy = dataclasses.replace(problem, energy_limit=roomy)
    no_deadline = dataclasses.replace(problem, horizon_s=None)
    names: list[str] = []
    try:
        if problem.horizon_s is not None and _plan_exists(no_deadline, deadline):
            names.append(f"the mission deadline horizon_s = {problem.horizon_s:g} s")
        if _plan_exists(no_energy, deadline):
            names.append(_energy_sentence(problem, roomy, deadline))
    except _OutOfTime:
        found = "; ".join(names)
        return (
            "infeasible; "
            + (f"binding: {found}; " if found else "")
            + "no time left to test the other limits"
        )
    if not names:
        return "infeasible: no plan exists even without the energy limits and the deadline"
    return "infeasible; binding: " + "; ".join(names)


def _energy_sentence(problem: AllocationProblem, roomy: np.ndarray, deadline: float) -> str:
    """The energy limit binds: which single type's budget, raised alone, would be enough."""
    kind = "per-agent" if problem.energy_model == "agent" else "per-type (all agents of a type)"
    single = []
    try:
        for k in range(problem.n_types):
            limits = problem.energy_limit.copy()
            limits[k] = roomy[k]
            if _plan_exists(dataclasses.replace(problem, energy_limit=limits), deadline):
                single.append(f"{problem.type_name(k)} ({problem.energy_limit[k]:g})")
    except _OutOfTime:
        return f"the {kind} energy limit (no time left to test each type alone)"
    which = f": raising {' or '.join(single)} alone is enough" if single else " (several types together)"
    return f"the {kind} energy limit{which}"
