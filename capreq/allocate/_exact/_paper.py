"""The "paper" formulation: the paper's model as printed plus only the corrections every model has.

The corrections are listed in capreq.allocate._exact._model; here x <= n_k r links flow and edge
use, and one T_large (the horizon plus the longest step) serves every time row. It is the baseline
the tightened arc model is measured against.
"""

from __future__ import annotations

from capreq.allocate._bounds import serial_horizon
from capreq.allocate._exact._model import Milp, add_agent_layer, core, edges, energy_type_rows, step
from capreq.allocate._problem import AllocationProblem
from capreq.allocate._pulp import import_pulp


def build_paper(problem: AllocationProblem, agent_layer: bool) -> Milp:
    """The paper's model as printed plus the shared corrections (x <= n_k r, one T_large)."""
    pulp = import_pulp()
    bounds_h = serial_horizon(problem) if problem.horizon_s is None else problem.horizon_s
    m = Milp(pulp.LpProblem("allocation_paper", pulp.LpMinimize))
    all_edges = [edges(problem, None, None, k) for k in range(problem.n_types)]
    core(problem, m, all_edges, ub_team=None, horizon=bounds_h)
    big = (
        bounds_h + float(max(step(problem, k, i, j) for k in range(problem.n_types) for i, j in all_edges[k]))
        if problem.n_tasks
        else 1.0
    )
    for (k, i, j), r in m.r.items():
        m.lp += (m.t[i] - m.t[j] + step(problem, k, i, j) <= big * (1 - r)), f"time_{k}_{i}_{j}"
        m.lp += (m.x[k, i, j] <= int(problem.fleet[k]) * r), f"link_up_{k}_{i}_{j}"
    if problem.energy_model == "type":
        energy_type_rows(problem, m)
    if agent_layer:
        add_agent_layer(problem, m, all_edges, symmetry=False)
    return m
