"""Routes and their earliest schedule: each task starts when the last agent of its team arrives."""

from __future__ import annotations

import graphlib
import itertools
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from capreq.allocate._problem import TOL, AllocationProblem

Route = tuple[int, list[int]]


@dataclass
class Schedule:
    """The earliest schedule of a set of routes."""

    teams: np.ndarray  # (K, M) int
    start_times: np.ndarray  # (M,), NaN where no agent comes
    makespan: float
    energy: float
    objective: float
    agent_energy: list[float]  # per route
    route_types: list[int]  # agent type of each route


def over_energy(problem: AllocationProblem, plan: Schedule) -> bool:
    """Does some agent of the plan exceed its own energy limit?"""
    return any(
        e > problem.energy_limit[k] * (1 + TOL) + TOL
        for e, k in zip(plan.agent_energy, plan.route_types, strict=True)
    )


def route_energy(problem: AllocationProblem, k: int, path: list[int]) -> float:
    """Energy of one agent's route."""
    return float(sum(problem.travel_energy[k, a, b] for a, b in itertools.pairwise(path)))


def schedule(problem: AllocationProblem, routes: list[Route]) -> Schedule:
    """Earliest start times for routes (each task starts when its last agent arrives); raises on a cycle."""
    n_tasks, s, u = problem.n_tasks, problem.start, problem.terminal
    teams = np.zeros((problem.n_types, n_tasks), dtype=np.int64)
    preds: list[set[int]] = [set() for _ in range(n_tasks)]
    for k, path in routes:
        inner = [n for n in path if n not in (s, u)]
        for a, b in itertools.pairwise(inner):
            preds[b].add(a)
        for n in inner:
            teams[k, n] += 1
    order = precedence_order(dict(enumerate(preds)))
    start = np.full(n_tasks, np.nan)
    arrivals: list[list[float]] = [[] for _ in range(n_tasks)]
    for k, path in routes:  # legs out of the depot arrive first
        if len(path) > 1 and path[1] not in (s, u):
            arrivals[path[1]].append(problem.travel_time[k, s, path[1]])
    nexts = next_legs(problem, routes)
    for task in order:
        start[task] = max(arrivals[task]) if arrivals[task] else 0.0
        for k, nxt in nexts[task]:
            if nxt != u:
                leave = start[task] + problem.task_time[k, task]
                arrivals[nxt].append(leave + problem.travel_time[k, task, nxt])
    for i in range(n_tasks):
        if teams[:, i].sum() == 0:
            start[i] = np.nan
    makespan, energies = 0.0, []
    for k, path in routes:
        makespan = max(makespan, route_finish(problem, k, path, start))
        energies.append(route_energy(problem, k, path))
    energy = float(sum(energies))
    objective = problem.energy_weight * energy + problem.time_weight * makespan
    return Schedule(teams, start, float(makespan), energy, float(objective), energies, [k for k, _ in routes])


def route_finish(problem: AllocationProblem, k: int, path: list[int], start: np.ndarray) -> float:
    """When an agent on this route reaches u, leaving each task when it ends."""
    clock, node = 0.0, path[0]
    for nxt in path[1:]:
        if node != problem.start:
            clock = start[node] + problem.task_time[k, node]
        clock += problem.travel_time[k, node, nxt]
        node = nxt
    return float(clock)


def next_legs(problem: AllocationProblem, routes: list[Route]) -> list[list[tuple[int, int]]]:
    """Per task, (agent type, next node) of every agent leaving it."""
    out: list[list[tuple[int, int]]] = [[] for _ in range(problem.n_tasks)]
    for k, path in routes:
        for a, b in itertools.pairwise(path):
            if a < problem.n_tasks:
                out[a].append((k, b))
    return out


def precedence_order(preds: Mapping[int, Iterable[int]]) -> list[int]:
    """Tasks in an order where each follows its predecessors (lowest index first); ValueError on a cycle."""
    sorter: graphlib.TopologicalSorter[int] = graphlib.TopologicalSorter()
    for task, before in preds.items():
        sorter.add(task, *before)
    try:
        sorter.prepare()
    except graphlib.CycleError as exc:
        raise ValueError(f"routes visit tasks {sorted(set(exc.args[1]))} in a cycle") from exc
    order: list[int] = []
    while sorter.is_active():
        ready = sorted(sorter.get_ready())
        order.extend(ready)
        sorter.done(*ready)
    return order
