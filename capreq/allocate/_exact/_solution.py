"""Between plans and model values: a known plan as a MIP start, and a solved model's routes."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from capreq.allocate._exact._model import Milp
from capreq.allocate._plans import Route, Schedule, decompose_flow
from capreq.allocate._problem import AllocationProblem
from capreq.allocate._teams import Preprocessed


def set_start(
    problem: AllocationProblem, pre: Preprocessed | None, m: Milp, routes: list[Route], plan: Schedule
) -> None:
    """Give every variable its value in a known plan (the MIP start)."""
    flow: dict = {}
    for k, path in routes:
        for a, b in itertools.pairwise(path):
            flow[k, a, b] = flow.get((k, a, b), 0) + 1
    for key, var in m.x.items():
        var.setInitialValue(flow.get(key, 0))
        m.r[key].setInitialValue(1 if flow.get(key, 0) > 0 else 0)
    for (k, i), var in m.y.items():
        var.setInitialValue(int(plan.teams[k, i]))
    for node, var in m.t.items():
        if node == problem.terminal:
            var.setInitialValue(_within(var, plan.makespan))
        elif node < problem.n_tasks:
            value = plan.start_times[node]
            var.setInitialValue(_within(var, float(value)) if np.isfinite(value) else var.lowBound or 0.0)
    if pre is not None and m.w:
        for var in m.w.values():
            var.setInitialValue(0)
        for i in range(problem.n_tasks):
            for n, team in enumerate(pre.teams[i]):
                if (i, n) in m.w and np.all(team <= plan.teams[:, i]):
                    m.w[i, n].setInitialValue(1)
                    break
    for (i, j), var in m.o.items():
        var.setInitialValue(int(any(flow.get((k, i, j), 0) > 0 for k in range(problem.n_types))))
    _start_agents(problem, m, routes)


def milp_routes(problem: AllocationProblem, m: Milp) -> list[Route]:
    """A solved model's routes: from its route columns, else its agent layer, else its arc flow."""
    if m.columns:
        return [
            (column.agent_type, column.path(problem))
            for column, var in m.columns
            for _ in range(round(var.varValue or 0.0))
        ]
    shape = (problem.n_types, problem.n_tasks + 2, problem.n_tasks + 2)
    if m.z:
        routes = []
        for agent, k in enumerate(m.agent_type):
            flow = np.zeros(shape)
            for (a, i, j), z in m.z.items():
                if a == agent and (z.varValue or 0) > 0.5:
                    flow[k, i, j] = 1
            if flow.any():
                routes.extend(decompose_flow(problem, flow))
        return routes
    flow = np.zeros(shape)
    for (k, i, j), x in m.x.items():
        flow[k, i, j] = round(x.varValue or 0.0)
    return decompose_flow(problem, flow)


def _within(var: Any, value: float) -> float:
    """value clipped to var's bounds: a plan's times can sit a rounding error outside them."""
    if var.lowBound is not None:
        value = max(value, var.lowBound)
    if var.upBound is not None:
        value = min(value, var.upBound)
    return value


def _start_agents(problem: AllocationProblem, m: Milp, routes: list[Route]) -> None:
    """Assign routes to agent indices of their type, lowest index first."""
    if not m.z:
        return
    for var in m.z.values():
        var.setInitialValue(0)
    free = {k: [a for a, kk in enumerate(m.agent_type) if kk == k] for k in range(problem.n_types)}
    for k, path in routes:
        agent = free[k].pop(0)
        for a, b in itertools.pairwise(path):
            if (agent, a, b) in m.z:
                m.z[agent, a, b].setInitialValue(1)
