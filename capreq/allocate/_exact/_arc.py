"""The "arc" formulation: the paper's decisions in capreq's tightened model, a much stronger relaxation.

The strong formulation's exact windows solve this model too, with a window's deadline as horizon.
What it adds (each row is valid for at least one optimal plan, so the optimum is kept):
- a horizon from the heuristic plan (t_u <= objective / C_t) and per-task earliest/latest starts;
  per-edge big-M = latest_i + step - earliest_j instead of one T_large, edges that cannot fit dropped;
- team choice over the enumerated minimal valid teams (y = sum of chosen team, exact when times and
  energies obey the triangle inequality and A >= 0; y >= chosen team otherwise);
- x <= min(n_k, most agents of type k any minimal team at i or j holds) * r;
- lifted time rows t_j >= (earliest_i + step) r_kij, and t_i >= earliest start of the chosen team;
- t_u >= t_i + (least time from task start to u of the chosen team) for every task, and per edge
  t_u >= t_i + tail_i + (step_kij + tail_j - tail_i) r_kij (no big-M);
- x_kij <= r_kij + sum of (team[k] - 1)^+ over the chosen teams at i and at j (x <= r unless a
  chosen team holds two agents of type k);
- workload: all travel and task time of type k fits in n_k * t_u;
- energy (agent model): type-k energy <= D_k * agents of type k used, and edges no single agent
  could afford are dropped; exact per-agent energy is then checked on the decoded routes, and the
  agent-indexed layer (with symmetry breaking) is added only when that check fails.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from capreq.allocate._bounds import Bounds, makespan_floor
from capreq.allocate._exact._clock import on_time
from capreq.allocate._exact._model import Milp, add_agent_layer, core, edges, energy_type_rows, step
from capreq.allocate._problem import AllocationProblem
from capreq.allocate._pulp import import_pulp
from capreq.allocate._teams import Preprocessed


def build_arc(
    problem: AllocationProblem,
    pre: Preprocessed,
    bounds: Bounds,
    agent_layer: bool,
    deadline: float = math.inf,
) -> Milp:
    """Build the tightened model; agent_layer adds exact per-agent routes and energy.

    Raises BuildTimeout between two parts of the build once `deadline` has passed.
    """
    pulp = import_pulp()
    m = Milp(pulp.LpProblem("allocation_arc", pulp.LpMinimize), bounds=bounds)
    all_edges = [edges(problem, pre, bounds, k) for k in range(problem.n_types)]
    core(problem, m, all_edges, ub_team=pre.team_ub, horizon=bounds.horizon)
    parts: list[Callable[[], None]] = [
        lambda: _time_bounds(problem, m, bounds),
        lambda: _linking_and_time(problem, m, bounds),
        (lambda: _team_choice(problem, pre, m, bounds))
        if pre.team_set
        else (lambda: _tails_without_teams(problem, m, bounds)),
        lambda: _tail_via_successor(problem, m, bounds),
        lambda: _workload(problem, m),
        lambda: _agents_and_order(problem, m),
        lambda: _energy_floor(problem, pre, m),
        (lambda: energy_type_rows(problem, m))
        if problem.energy_model == "type"
        else (lambda: _energy_per_agent_relaxed(problem, m)),
    ]
    if agent_layer:
        parts.append(lambda: add_agent_layer(problem, m, all_edges, symmetry=True))
    for part in parts:
        on_time(deadline)
        part()
    return m


def _time_bounds(problem: AllocationProblem, m: Milp, bounds: Bounds) -> None:
    """Earliest/latest start of every task that needs a team, and t_u >= every task's tail."""
    needs = problem.needs_team()
    for i in range(problem.n_tasks):
        if needs[i]:
            m.t[i].lowBound = float(bounds.earliest[i])
            m.t[i].upBound = float(bounds.latest[i])
    m.t[problem.terminal].lowBound = min(makespan_floor(problem, bounds), bounds.horizon)


def _linking_and_time(problem: AllocationProblem, m: Milp, bounds: Bounds) -> None:
    """x <= U r with a per-edge U; per-edge big-M time rows plus their lifted forms."""
    s, u, n_tasks = problem.start, problem.terminal, problem.n_tasks
    latest_u = bounds.horizon
    for (k, i, j), r in m.r.items():
        m.lp += (m.x[k, i, j] <= m.x[k, i, j].upBound * r), f"link_up_{k}_{i}_{j}"
        gap = step(problem, k, i, j)
        if i == s:
            m.lp += (m.t[j] >= gap * r), f"time_{k}_{i}_{j}"
            continue
        early_i = bounds.earliest[i]
        late_i = bounds.latest[i] if i < n_tasks else latest_u
        early_j = bounds.earliest[j] if j < n_tasks else 0.0
        big = late_i + gap - early_j
        if big > 0:
            m.lp += (m.t[j] >= m.t[i] + gap - big * (1 - r)), f"time_{k}_{i}_{j}"
        if j != u:
            m.lp += (m.t[j] >= (early_i + gap) * r), f"time_lifted_{k}_{i}_{j}"


def _team_choice(problem: AllocationProblem, pre: Preprocessed, m: Milp, bounds: Bounds) -> None:
    """Pick one enumerated minimal team per task; its types fix an earliest start and a tail to u."""
    pulp = import_pulp()
    u = problem.terminal
    needs = problem.needs_team()
    for i in range(problem.n_tasks):
        teams = pre.teams[i]
        if not needs[i]:
            if pre.exact_minimal:  # the empty team is the only minimal one: nobody goes there
                for k in range(problem.n_types):
                    m.lp += m.y[k, i] == 0, f"no_team_{k}_{i}"
            continue
        choice = [m.lp.add_variable(f"w_{i}_{n}", cat="Binary") for n in range(len(teams))]
        for n, var in enumerate(choice):
            m.w[i, n] = var
        m.lp += pulp.lpSum(choice) == 1, f"team_choice_{i}"
        for k in range(problem.n_types):
            chosen = pulp.lpSum(int(team[k]) * var for team, var in zip(teams, choice, strict=True))
            if pre.exact_minimal:
                m.lp += m.y[k, i] == chosen, f"team_is_choice_{k}_{i}"
            else:
                m.lp += m.y[k, i] >= chosen, f"team_covers_choice_{k}_{i}"
        m.lp += (
            (m.t[i] >= pulp.lpSum(float(a) * v for a, v in zip(bounds.team_start[i], choice, strict=True))),
            f"team_start_{i}",
        )
        m.lp += (
            (
                m.t[u]
                >= m.t[i] + pulp.lpSum(float(b) * v for b, v in zip(bounds.team_tail[i], choice, strict=True))
            ),
            f"tail_{i}",
        )
    if pre.exact_minimal:
        _link_with_team(problem, pre, m)


def _link_with_team(problem: AllocationProblem, pre: Preprocessed, m: Milp) -> None:
    """x_kij <= r_kij + sum_n (team_n[k] - 1)^+ w_in at both ends: one agent unless the team has more.

    Valid because y = the chosen team (exact minimal teams) and an edge carries at most y agents;
    it replaces x <= U r (r = x / U in the LP) by x <= r whenever no chosen team doubles type k.
    """
    pulp = import_pulp()
    n_tasks = problem.n_tasks
    for (k, i, j), x in m.x.items():
        for end in (i, j):
            if end >= n_tasks or not any((end, n) in m.w for n in range(len(pre.teams[end]))):
                continue
            extra = [
                (int(team[k]) - 1) * m.w[end, n]
                for n, team in enumerate(pre.teams[end])
                if team[k] > 1 and (end, n) in m.w
            ]
            m.lp += x <= m.r[k, i, j] + pulp.lpSum(extra), f"link_team_{k}_{i}_{j}_{end}"


def _tail_via_successor(problem: AllocationProblem, m: Milp, bounds: Bounds) -> None:
    """t_u >= t_i + tail_i + (step_kij + tail_j - tail_i) r_kij: the hull of the edge's two cases.

    With r = 0 it is the plain tail row; with r = 1 the agent reaches j at t_i + step and j's team
    still needs tail_j to reach u. No big-M, so a fractional r still pushes t_u up.
    """
    n_tasks, u = problem.n_tasks, problem.terminal
    for (k, i, j), r in m.r.items():
        if i < n_tasks and j < n_tasks:
            extra = step(problem, k, i, j) + float(bounds.tail[j]) - float(bounds.tail[i])
            if extra > 0:
                m.lp += (m.t[u] >= m.t[i] + float(bounds.tail[i]) + extra * r), f"tail_via_{k}_{i}_{j}"


def _tails_without_teams(problem: AllocationProblem, m: Milp, bounds: Bounds) -> None:
    """Without a team list: t_u >= t_i + the least tail of any type that can serve task i."""
    needs = problem.needs_team()
    for i in np.flatnonzero(needs):
        m.lp += m.t[problem.terminal] >= m.t[int(i)] + float(bounds.tail[i]), f"tail_{i}"


def _agents_and_order(problem: AllocationProblem, m: Milp) -> None:
    """Agents of type k used >= any team's count of k; no two tasks precede each other."""
    pulp = import_pulp()
    s = problem.start
    for k in range(problem.n_types):
        used = pulp.lpSum(x for (kk, i, j), x in m.x.items() if kk == k and i == s)
        for i in range(problem.n_tasks):
            if m.y[k, i].upBound and m.y[k, i].upBound > 0:
                m.lp += used >= m.y[k, i], f"agents_cover_team_{k}_{i}"
    order: dict[tuple[int, int], Any] = {}  # PuLP variables
    for (k, i, j), r in m.r.items():
        if i < problem.n_tasks and j < problem.n_tasks:
            if (i, j) not in order:
                order[i, j] = m.lp.add_variable(f"o_{i}_{j}", cat="Binary")
            m.lp += r <= order[i, j], f"order_link_{k}_{i}_{j}"
    for (i, j), var in order.items():
        if i < j and (j, i) in order:
            m.lp += var + order[j, i] <= 1, f"order_antisymmetric_{i}_{j}"
    m.o = order


def _workload(problem: AllocationProblem, m: Milp) -> None:
    """Every agent's route time is at most t_u, so type k's total route time is at most n_k t_u."""
    pulp = import_pulp()
    for k in range(problem.n_types):
        travel = [problem.travel_time[k, i, j] * x for (kk, i, j), x in m.x.items() if kk == k]
        work = [problem.task_time[k, i] * m.y[k, i] for i in range(problem.n_tasks)]
        if travel:
            m.lp += (
                (pulp.lpSum(travel + work) <= int(problem.fleet[k]) * m.t[problem.terminal]),
                f"workload_{k}",
            )


def _energy_per_agent_relaxed(problem: AllocationProblem, m: Milp) -> None:
    """Type-k energy <= D_k times the agents of type k used (implied by the per-agent limits)."""
    pulp = import_pulp()
    s = problem.start
    for k in range(problem.n_types):
        terms = [problem.travel_energy[k, i, j] * x for (kk, i, j), x in m.x.items() if kk == k]
        used = [x for (kk, i, j), x in m.x.items() if kk == k and i == s]
        if terms:
            m.lp += (pulp.lpSum(terms) <= problem.energy_limit[k] * pulp.lpSum(used)), f"energy_agents_{k}"


def _energy_floor(problem: AllocationProblem, pre: Preprocessed, m: Milp) -> None:
    """Each of the y_ki agents at task i rides at least s -> i -> u, so type-k energy is at least that."""
    pulp = import_pulp()
    s, u = problem.start, problem.terminal
    for k in range(problem.n_types):
        terms = [problem.travel_energy[k, i, j] * x for (kk, i, j), x in m.x.items() if kk == k]
        if not terms:
            continue
        total = pulp.lpSum(terms)
        for i in range(problem.n_tasks):
            least = pre.energy_sp[k, s, i] + pre.energy_sp[k, i, u]
            if m.y[k, i].upBound and least > 0:
                m.lp += total >= least * m.y[k, i], f"energy_floor_{k}_{i}"
