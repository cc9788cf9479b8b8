"""What every exact model shares: the built model, its allowed edges, its core rows, the agent layer.

Corrections to the paper's printed model, applied to every formulation (paper, arc, and the strong
formulation's windows): x and y are integer; there are no edges into s, out of u, s -> u or
self-loops; waiting at a task is allowed (the time rows are inequalities); T_large is derived from a
horizon that provably keeps an optimum; each time row asks for a step of at least EPS_S so that
zero-time instances cannot close a cycle of phantom agents.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from capreq.allocate._bounds import EPS_S, Bounds
from capreq.allocate._problem import TOL, AllocationProblem
from capreq.allocate._pulp import import_pulp
from capreq.allocate._teams import Preprocessed


@dataclass
class Milp:
    """A built model and its variables (dicts keyed by index tuples)."""

    lp: Any
    x: dict = field(default_factory=dict)  # (k, i, j) -> integer flow
    r: dict = field(default_factory=dict)  # (k, i, j) -> binary edge use
    y: dict = field(default_factory=dict)  # (k, i) -> integer team count
    t: dict = field(default_factory=dict)  # node -> start time (u: makespan)
    w: dict = field(default_factory=dict)  # (i, team index) -> binary team choice
    z: dict = field(default_factory=dict)  # (agent, i, j) -> binary, agent-indexed layer
    o: dict = field(default_factory=dict)  # (i, j) -> binary: some agent goes from task i to task j
    agent_type: list[int] = field(default_factory=list)
    columns: list = field(default_factory=list)  # (RouteColumn, integer var): agents on that route
    bounds: Bounds | None = None


def edges(
    problem: AllocationProblem, pre: Preprocessed | None, bounds: Bounds | None, k: int
) -> list[tuple[int, int]]:
    """Allowed edges of type k; with pre/bounds, edges no optimal plan uses are left out."""
    s, u, tasks = problem.start, problem.terminal, range(problem.n_tasks)
    out = [(s, j) for j in tasks] + [(i, j) for i in tasks for j in tasks if i != j] + [(i, u) for i in tasks]
    if pre is None or bounds is None:
        return out
    keep = []
    limit = problem.energy_limit[k] * (1 + TOL) + TOL
    for i, j in out:
        if any(n < problem.n_tasks and pre.team_ub[k, n] == 0 for n in (i, j)):
            continue
        if pre.energy_sp[k, s, i] + problem.travel_energy[k, i, j] + pre.energy_sp[k, j, u] > limit:
            continue
        if (
            i < problem.n_tasks
            and j < problem.n_tasks
            and bounds.earliest[i] + step(problem, k, i, j) > bounds.latest[j] + TOL
        ):
            continue
        keep.append((i, j))
    return keep


def step(problem: AllocationProblem, k: int, i: int, j: int) -> float:
    """Least time between t_i and t_j when an agent of type k takes edge (i, j)."""
    stay = problem.task_time[k, i] if i < problem.n_tasks else 0.0
    return max(stay + problem.travel_time[k, i, j], EPS_S)


def core(
    problem: AllocationProblem, m: Milp, all_edges: list, ub_team: np.ndarray | None, horizon: float
) -> None:
    """Variables, objective, requirements, flow conservation, fleet, size cap and x >= r."""
    pulp = import_pulp()
    s, u = problem.start, problem.terminal
    m.t[s] = 0.0
    for i in range(problem.n_tasks):
        m.t[i] = m.lp.add_variable(f"t_{i}", 0, horizon)
    m.t[u] = m.lp.add_variable("t_u", 0, horizon)
    for k in range(problem.n_types):
        for i, j in all_edges[k]:
            cap = int(problem.fleet[k]) if ub_team is None else _edge_cap(problem, ub_team, k, i, j)
            m.x[k, i, j] = m.lp.add_variable(f"x_{k}_{i}_{j}", 0, cap, cat="Integer")
            m.r[k, i, j] = m.lp.add_variable(f"r_{k}_{i}_{j}", cat="Binary")
        for i in range(problem.n_tasks):
            cap = int(problem.fleet[k]) if ub_team is None else int(ub_team[k, i])
            m.y[k, i] = m.lp.add_variable(f"y_{k}_{i}", 0, cap, cat="Integer")
    energy = pulp.lpSum(problem.travel_energy[k, i, j] * x for (k, i, j), x in m.x.items())
    m.lp += problem.energy_weight * energy + problem.time_weight * m.t[u], "objective"
    for i in range(problem.n_tasks):
        needed = np.flatnonzero(problem.requirements[:, i] > problem.tol)
        if len(needed):  # a level model adds descending binaries per type here
            upper = problem.fleet if ub_team is None else ub_team[:, i]
            team = [m.y[k, i] for k in range(problem.n_types)]
            have = problem.capability_terms(m.lp, team, upper, f"team_{i}")
            for c in needed:
                m.lp += have[c] >= problem.requirements[c, i] - problem.tol, f"requirement_{c}_{i}"
        if problem.max_team_size is not None:
            m.lp += (
                (pulp.lpSum(m.y[k, i] for k in range(problem.n_types)) <= problem.max_team_size),
                f"team_size_{i}",
            )
    for k in range(problem.n_types):
        into: dict[int, list] = {n: [] for n in range(problem.n_tasks + 2)}
        out: dict[int, list] = {n: [] for n in range(problem.n_tasks + 2)}
        for i, j in all_edges[k]:
            out[i].append(m.x[k, i, j])
            into[j].append(m.x[k, i, j])
        for i in range(problem.n_tasks):
            m.lp += pulp.lpSum(into[i]) == pulp.lpSum(out[i]), f"flow_{k}_{i}"
            m.lp += m.y[k, i] == pulp.lpSum(into[i]), f"team_flow_{k}_{i}"
        m.lp += pulp.lpSum(out[s]) <= int(problem.fleet[k]), f"fleet_{k}"
    for key, r in m.r.items():
        m.lp += m.x[key] >= r, "link_low_{}_{}_{}".format(*key)


def _edge_cap(problem: AllocationProblem, ub_team: np.ndarray, k: int, i: int, j: int) -> int:
    """Most agents of type k an optimal plan sends along (i, j)."""
    cap = int(problem.fleet[k])
    for node in (i, j):
        if node < problem.n_tasks:
            cap = min(cap, int(ub_team[k, node]))
    return cap


def energy_type_rows(problem: AllocationProblem, m: Milp) -> None:
    """The paper's energy row: all agents of type k together within energy_limit[k]."""
    pulp = import_pulp()
    for k in range(problem.n_types):
        terms = [problem.travel_energy[k, i, j] * x for (kk, i, j), x in m.x.items() if kk == k]
        m.lp += pulp.lpSum(terms) <= problem.energy_limit[k], f"energy_type_{k}"


def add_agent_layer(problem: AllocationProblem, m: Milp, all_edges: list, symmetry: bool) -> None:
    """One binary route per agent summing to x; each agent within its own energy limit."""
    pulp = import_pulp()
    s = problem.start
    agent = 0
    for k in range(problem.n_types):
        first = agent
        for _ in range(int(problem.fleet[k])):
            m.agent_type.append(k)
            into: dict[int, list] = {n: [] for n in range(problem.n_tasks + 2)}
            out: dict[int, list] = {n: [] for n in range(problem.n_tasks + 2)}
            for i, j in all_edges[k]:
                z = m.z[agent, i, j] = m.lp.add_variable(f"z_{agent}_{i}_{j}", cat="Binary")
                out[i].append(z)
                into[j].append(z)
            for i in range(problem.n_tasks):
                m.lp += pulp.lpSum(into[i]) == pulp.lpSum(out[i]), f"agent_flow_{agent}_{i}"
            m.lp += pulp.lpSum(out[s]) <= 1, f"agent_leaves_once_{agent}"
            m.lp += (
                (
                    pulp.lpSum(problem.travel_energy[k, i, j] * m.z[agent, i, j] for i, j in all_edges[k])
                    <= problem.energy_limit[k]
                ),
                f"energy_agent_{agent}",
            )
            if symmetry and agent > first:  # identical agents: use them in index order
                m.lp += (
                    (
                        pulp.lpSum(m.z[agent, s, j] for ss, j in all_edges[k] if ss == s)
                        <= pulp.lpSum(m.z[agent - 1, s, j] for ss, j in all_edges[k] if ss == s)
                    ),
                    f"symmetry_{agent}",
                )
            agent += 1
        for i, j in all_edges[k]:
            m.lp += (
                (pulp.lpSum(m.z[a, i, j] for a in range(first, agent)) == m.x[k, i, j]),
                f"agent_sum_{k}_{i}_{j}",
            )
