"""From a solved model's integer flows to one route per agent."""

from __future__ import annotations

import numpy as np

from capreq.allocate._plans._schedule import Route, route_energy
from capreq.allocate._problem import TOL, AllocationProblem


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
