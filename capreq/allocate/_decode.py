"""From integer flows to one route per agent, and from routes to the earliest consistent schedule."""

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


def decompose_flow(problem: AllocationProblem, flow: np.ndarray) -> list[Route]:
    """Split integer flows x[k, i, j] into one s -> ... -> u path per agent (cycles are dropped).

    Paths are then re-paired where two agents of a type meet at a task, so that as far as possible
    no agent exceeds its own energy limit (any pairing carries the same flow).
    """
    flow = np.rint(np.asarray(flow)).astype(np.int64).clip(min=0)
    s, u = problem.start, problem.terminal
    routes: list[Route] = []
    for k in range(problem.n_types):
        left = flow[k].copy()
        paths = []
        while left[s].sum() > 0:
            path, node, seen = [s], s, {s}
            while node != u:
                nxt = int(np.argmax(left[node]))
                if left[node, nxt] <= 0:
                    break  # conservation broken: stop this path here
                left[node, nxt] -= 1
                if nxt in seen:  # a cycle (only possible with zero times): cut it out
                    cut = path.index(nxt)
                    path = path[: cut + 1]
                    node = nxt
                    continue
                path.append(nxt)
                seen.add(nxt)
                node = nxt
            if path[-1] != u:
                path.append(u)
            paths.append(path)
        if problem.energy_model == "agent":
            paths = _repair_energy(problem, k, paths)
        routes.extend((k, p) for p in paths)
    return routes


def over_energy(problem: AllocationProblem, plan: Schedule) -> bool:
    """Does some agent of the plan exceed its own energy limit?"""
    return any(
        e > problem.energy_limit[k] * (1 + TOL) + TOL
        for e, k in zip(plan.agent_energy, plan.route_types, strict=True)
    )


def route_energy(problem: AllocationProblem, k: int, path: list[int]) -> float:
    """Energy of one agent's route."""
    return float(sum(problem.travel_energy[k, a, b] for a, b in itertools.pairwise(path)))


def _repair_energy(problem: AllocationProblem, k: int, paths: list[list[int]]) -> list[list[int]]:
    """Swap route tails at shared tasks while that lowers the worst energy overrun of type k."""
    limit = problem.energy_limit[k] * (1 + TOL) + TOL
    if not paths:
        return paths
    for _ in range(50 * max(1, len(paths))):
        energies = [route_energy(problem, k, p) for p in paths]
        worst = int(np.argmax(energies))
        if energies[worst] <= limit:
            return paths
        best = None
        for other, path in enumerate(paths):
            if other == worst:
                continue
            for pos, node in enumerate(paths[worst][1:-1], start=1):
                if node not in path:
                    continue
                at = path.index(node)
                a = paths[worst][: pos + 1] + path[at + 1 :]
                b = path[: at + 1] + paths[worst][pos + 1 :]
                peak = max(route_energy(problem, k, a), route_energy(problem, k, b))
                if peak < energies[worst] - TOL and (best is None or peak < best[0]):
                    best = (peak, other, a, b)
        if best is None:
            return paths
        _, other, a, b = best
        paths[worst], paths[other] = a, b
    return paths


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
