"""Why an allocation is infeasible: which energy limit or deadline binds."""

from __future__ import annotations

import dataclasses

import numpy as np

from capreq.allocate._exact import build_paper
from capreq.allocate._problem import AllocationProblem
from capreq.allocate._search import heuristic_plan
from capreq.allocate._solvers import run
from capreq.allocate._teams import preprocess
from capreq.errors import InfeasibleError


def _plan_exists(problem: AllocationProblem) -> bool:
    """A quick existence test: the heuristic, then a short MILP without fallback."""
    try:
        pre = preprocess(problem)
    except InfeasibleError:
        return False
    # a probe, not a search: the seed orders and a few moves
    heur = heuristic_plan(problem, pre, seconds=0.3, max_evaluations=10 * problem.n_tasks)
    if heur is not None and (problem.horizon_s is None or heur.plan.makespan <= problem.horizon_s * 1.000001):
        return True

    m = build_paper(problem, agent_layer=problem.energy_model == "agent")
    return run(m.lp, "cbc", 5.0, 1, warm=False).state.has_solution  # a quick probe


def binding_limit(problem: AllocationProblem) -> str:
    """A sentence naming the limit whose removal makes the problem feasible."""
    roomy = np.full(problem.n_types, float(problem.travel_energy.sum() + 1.0))
    no_energy = dataclasses.replace(problem, energy_limit=roomy)
    no_deadline = dataclasses.replace(problem, horizon_s=None)
    names = []
    if problem.horizon_s is not None and _plan_exists(no_deadline):
        names.append(f"the mission deadline horizon_s = {problem.horizon_s:g} s")
    if _plan_exists(no_energy):
        kind = "per-agent" if problem.energy_model == "agent" else "per-type (all agents of a type)"
        single = []
        for k in range(problem.n_types):
            limits = problem.energy_limit.copy()
            limits[k] = roomy[k]
            if _plan_exists(dataclasses.replace(problem, energy_limit=limits)):
                single.append(f"{problem.type_name(k)} ({problem.energy_limit[k]:g})")
        which = f": raising {' or '.join(single)} alone is enough" if single else " (several types together)"
        names.append(f"the {kind} energy limit{which}")
    if not names:
        return "infeasible: no plan exists even without the energy limits and the deadline"
    return "infeasible; binding: " + "; ".join(names)
