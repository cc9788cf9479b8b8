"""A fast plan without a solver: greedy insertion of minimal valid teams, then order local search."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from capreq.allocate.decode import Route, Schedule, schedule
from capreq.allocate.problem import TOL, AllocationProblem
from capreq.allocate.teams import Preprocessed


@dataclass
class _Agent:
    """One agent's state while routes are built."""

    kind: int
    node: int
    free_at: float = 0.0  # when it can leave its node
    energy: float = 0.0
    path: list[int] = field(default_factory=list)


@dataclass
class HeuristicPlan:
    """Routes and their earliest schedule."""

    routes: list[Route]
    plan: Schedule
    evaluations: int


def greedy_plan(problem: AllocationProblem, pre: Preprocessed, order: list[int]) -> list[Route] | None:
    """Serve tasks in `order`; each gets the minimal team and agents that add the least to the objective."""
    s, u = problem.start, problem.terminal
    agents = [_Agent(k, s, path=[s]) for k in range(problem.n_types) for _ in range(problem.fleet[k])]
    by_type = [[a for a in agents if a.kind == k] for k in range(problem.n_types)]
    makespan = 0.0
    type_energy = np.zeros(problem.n_types)
    for task in order:
        if not problem.needs_team()[task]:
            continue
        best = None
        for team in pre.teams[task]:
            pick = _pick_agents(problem, by_type, team, task, makespan, type_energy)
            if pick is not None and (best is None or pick[0] < best[0]):
                best = pick
        if best is None:
            return None
        _, start, chosen = best
        for agent in chosen:
            type_energy[agent.kind] += _leg_energy(problem, agent, task)
            agent.energy += problem.travel_energy[agent.kind, agent.node, task]
            agent.node, agent.free_at = task, start + problem.task_time[agent.kind, task]
            agent.path.append(task)
            makespan = max(makespan, agent.free_at + problem.travel_time[agent.kind, task, u])
    return [(a.kind, [*a.path, u]) for a in agents if len(a.path) > 1]


def _leg_energy(problem: AllocationProblem, agent: _Agent, task: int) -> float:
    """Change of the agent's total energy (its return to u included) when it also serves task."""
    e, u = problem.travel_energy[agent.kind], problem.terminal
    back = 0.0 if agent.node == problem.start else e[agent.node, u]
    return e[agent.node, task] + e[task, u] - back


def _pick_agents(problem: AllocationProblem, by_type: list[list[_Agent]], team: np.ndarray, task: int,
                 makespan: float, type_energy: np.ndarray) -> tuple[float, float, list[_Agent]] | None:
    """Agents for `team` at `task`: score each selection rule by its objective increase; best wins."""
    u = problem.terminal
    best = None
    for rule in ("arrival", "energy"):
        chosen: list[_Agent] = []
        for k in np.flatnonzero(team):
            fits = [a for a in by_type[k] if _energy_ok(problem, a, task, type_energy)]
            if len(fits) < team[k]:
                return None
            if rule == "arrival":
                fits.sort(key=lambda a: (a.free_at + problem.travel_time[k, a.node, task],
                                         _leg_energy(problem, a, task)))
            else:
                fits.sort(key=lambda a: (_leg_energy(problem, a, task),
                                         a.free_at + problem.travel_time[k, a.node, task]))
            chosen.extend(fits[:team[k]])
        start = max(a.free_at + problem.travel_time[a.kind, a.node, task] for a in chosen)
        finish = max(start + problem.task_time[a.kind, task] + problem.travel_time[a.kind, task, u]
                     for a in chosen)
        energy = sum(_leg_energy(problem, a, task) for a in chosen)
        score = (problem.energy_weight * energy + problem.time_weight * max(0.0, finish - makespan)
                 + 1e-6 * start)  # earlier starts break ties: they leave room for later tasks
        if best is None or score < best[0]:
            best = (score, start, chosen)
    return best


def _energy_ok(problem: AllocationProblem, agent: _Agent, task: int, type_energy: np.ndarray) -> bool:
    """Can the agent also serve task and still get home within its (or its type's) energy limit?"""
    limit = problem.energy_limit[agent.kind] * (1 + TOL) + TOL
    if problem.energy_model == "type":
        return type_energy[agent.kind] + _leg_energy(problem, agent, task) <= limit
    e = problem.travel_energy[agent.kind]
    return agent.energy + e[agent.node, task] + e[task, problem.terminal] <= limit


def heuristic_plan(problem: AllocationProblem, pre: Preprocessed, seconds: float = 10.0,
                   rng: np.random.Generator | None = None,
                   max_evaluations: int | None = None) -> HeuristicPlan | None:
    """Greedy over several task orders, then swap/move local search on the order.

    The search stops after 10 M evaluations without improvement or max_evaluations (default
    30 M + 100) in all, so the same seed gives the same plan; `seconds` is only a guard for
    overloaded machines (when it trips, the plan can depend on the machine's speed).
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    deadline = time.perf_counter() + seconds
    cap = max_evaluations if max_evaluations is not None else 30 * problem.n_tasks + 100
    evaluations = 0
    best: tuple[float, list[int], list[Route], Schedule] | None = None

    def consider(order: list[int]) -> bool:
        nonlocal best, evaluations
        evaluations += 1
        routes = greedy_plan(problem, pre, order)
        if routes is None:
            return False
        plan = schedule(problem, routes)
        if best is None or plan.objective < best[0] - TOL:
            best = (plan.objective, list(order), routes, plan)
            return True
        return False

    for order in _seed_orders(problem, pre):
        consider(order)
    stall = 0
    while evaluations < cap and stall < 10 * max(1, problem.n_tasks) and time.perf_counter() < deadline:
        base = best[1] if best is not None else list(rng.permutation(problem.n_tasks))
        improved = consider(neighbour_order(base, rng))
        stall = 0 if improved else stall + 1
    if best is None:
        return None
    return HeuristicPlan(best[2], best[3], evaluations)


def _seed_orders(problem: AllocationProblem, pre: Preprocessed) -> list[list[int]]:
    """Task orders to start from: by distance from the depot, by task length, and by index."""
    s, u = problem.start, problem.terminal
    tasks = np.arange(problem.n_tasks)
    reach = np.where(pre.reach, pre.time_sp[:, s, :problem.n_tasks], np.inf).min(axis=0)
    back = np.where(pre.reach, pre.time_sp[:, :problem.n_tasks, u], np.inf).min(axis=0)
    length = np.where(pre.reach, problem.task_time, 0).max(axis=0)
    keys = [reach, -reach, -(reach + length + back), back - reach, -length, tasks]
    return [list(np.argsort(key, kind="stable")) for key in keys]


def neighbour_order(order: list[int], rng: np.random.Generator) -> list[int]:
    """Swap two tasks or move one task elsewhere in the order."""
    order = list(order)
    if len(order) < 2:
        return order
    i, j = rng.choice(len(order), size=2, replace=False)
    if rng.random() < 0.5:
        order[i], order[j] = order[j], order[i]
    else:
        order.insert(j, order.pop(i))
    return order
