"""Routing instances where OR-Tools and PyVRP apply, the peers' translations, and capreq's evaluation.

A routing instance is an `AllocationProblem` with one agent type, one capability and a requirement
of 1 per task: every task needs exactly one agent, so no team synchronisation. The peers solve it
under the same time limit; each peer plan is then scheduled and costed by capreq itself
(`capreq.allocate` schedule, `check_plan`), so the ratios compare the same objective
C_d * energy + C_t * makespan on closed tours from the depot.

OR-Tools expresses that objective exactly: arc cost C_d * energy, a time dimension whose global span
(the makespan, every vehicle starting at 0) costs C_t, and an energy dimension capped by the battery.
PyVRP has no makespan term: it gets C_d * energy as distance cost and C_t * route duration as
duration cost (exact for one agent, the sum of route durations for several), the battery as
`max_distance`, and its plan is evaluated under capreq's objective.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass

import numpy as np

from capreq.allocate import AllocationProblem, AllocationResult, check_plan
from capreq.status import SolverStatus

SCALE = 1000  # peers work in integers: metres and seconds to millimetres and milliseconds
WEIGHT_SCALE = 100  # and the weights C_d, C_t to hundredths
FAMILIES = ("tsp", "minsum", "minmax", "mixed", "mixed_energy")


@dataclass
class PeerPlan:
    """A peer's plan as capreq routes, costed by capreq; `exact` says whether the peer optimised it."""

    objective: float
    seconds: float
    checked: bool
    exact: bool
    routes: list[tuple[int, list[int]]]


def routing_instance(family: str, n_tasks: int, seed: int) -> AllocationProblem:
    """A seeded routing instance of `family` (see FAMILIES): tasks uniform in a 100 x 100 m square.

    "tsp": one agent, C_d = C_t = 1; "minsum": 4 agents, energy only (C_t = 0); "minmax": 4 agents,
    makespan only (C_d = 0); "mixed": 4 agents, C_d = C_t = 1; "mixed_energy": the same with a
    battery of 40 % of one agent's nearest-neighbour tour (at least a round trip to the furthest task).
    Travel: 1 m/s, 1 energy unit per metre, tasks take 0 s, depot at the centre.
    """
    if family not in FAMILIES:
        raise ValueError(f"unknown routing family {family!r}; choose from {FAMILIES}")
    rng = np.random.default_rng([n_tasks, seed, FAMILIES.index(family)])
    points = np.round(rng.uniform(0.0, 100.0, size=(n_tasks, 2)), 1)
    nodes = np.vstack([points, [[50.0, 50.0], [50.0, 50.0]]])
    dist = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)
    agents = 1 if family == "tsp" else 4
    weights = {"minsum": (1.0, 0.0), "minmax": (0.0, 1.0)}.get(family, (1.0, 1.0))
    limit = 1e9
    if family == "mixed_energy":
        limit = max(2.05 * float(dist[n_tasks, :n_tasks].max()), 0.4 * _nearest_tour(dist, n_tasks))
    return AllocationProblem(
        capabilities=np.ones((1, 1)),
        requirements=np.ones((1, n_tasks)),
        fleet=np.array([agents]),
        travel_time=dist[None],
        task_time=np.zeros((1, n_tasks)),
        travel_energy=dist[None],
        energy_limit=np.array([limit]),
        energy_weight=weights[0],
        time_weight=weights[1],
        max_team_size=1,
    )


def _nearest_tour(dist: np.ndarray, n_tasks: int) -> float:
    """Length of the nearest-neighbour tour from the depot (node n_tasks) through every task."""
    here, left, total = n_tasks, set(range(n_tasks)), 0.0
    while left:
        nxt = min(left, key=lambda j: dist[here, j])
        total += dist[here, nxt]
        here = nxt
        left.remove(nxt)
    return total + dist[here, n_tasks]


def evaluate(problem: AllocationProblem, tours: list[list[int]], seconds: float, exact: bool) -> PeerPlan:
    """Cost task tours (no depots) under capreq's objective and run `check_plan` on them.

    One agent per task means nobody waits: each task starts when its agent arrives.
    """
    k, s, u = 0, problem.start, problem.terminal
    routes = [(k, [s, *tour, u]) for tour in tours if tour]
    starts = np.full(problem.n_tasks, np.nan)
    teams = np.zeros((1, problem.n_tasks), dtype=np.int64)
    energy, makespan = 0.0, 0.0
    for _, path in routes:
        clock = 0.0
        for a, b in itertools.pairwise(path):
            clock += problem.travel_time[k, a, b] + (problem.task_time[k, a] if a != s else 0.0)
            energy += problem.travel_energy[k, a, b]
            if b != u:
                starts[b], teams[k, b] = clock, teams[k, b] + 1
        makespan = max(makespan, clock)
    objective = problem.energy_weight * energy + problem.time_weight * makespan
    result = AllocationResult(
        SolverStatus.FEASIBLE, objective, np.nan, np.nan, seconds, teams, routes, starts, makespan, energy
    )
    checked = not check_plan(problem, result)
    return PeerPlan(objective if checked else float("nan"), seconds, checked, exact, routes)


def _limited(problem: AllocationProblem) -> bool:
    """Does the battery bind at all (instances without one carry 1e9)?"""
    return float(problem.energy_limit[0]) < 1e8


def _matrices(problem: AllocationProblem) -> tuple[np.ndarray, np.ndarray]:
    """(M+1, M+1) energy and time with the depot as node M: out of the depot from s, into it to u."""
    n = problem.n_tasks
    idx = [*range(n), problem.start]
    back = [*range(n), problem.terminal]
    energy = problem.travel_energy[0][np.ix_(idx, back)]
    times = problem.travel_time[0][np.ix_(idx, back)] + np.append(problem.task_time[0], 0.0)[:, None]
    np.fill_diagonal(energy, 0.0)
    np.fill_diagonal(times, 0.0)
    return energy, times


def solve_ortools(problem: AllocationProblem, time_limit_s: float, seed: int = 0) -> PeerPlan | None:
    """OR-Tools' routing solver (guided local search) on capreq's exact objective."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2  # optional: the [bench] extra

    began = time.perf_counter()
    energy, times = _matrices(problem)
    n, depot = problem.n_tasks, problem.n_tasks
    vehicles = int(problem.fleet[0])
    arc = np.rint(energy * SCALE * WEIGHT_SCALE * problem.energy_weight).astype(np.int64)
    step = np.ceil(times * SCALE).astype(np.int64)
    spend = np.ceil(energy * SCALE).astype(np.int64)
    manager = pywrapcp.RoutingIndexManager(n + 1, vehicles, depot)
    routing = pywrapcp.RoutingModel(manager)

    def callback(table: np.ndarray) -> int:
        rows = table.tolist()
        return routing.RegisterTransitCallback(
            lambda a, b: rows[manager.IndexToNode(a)][manager.IndexToNode(b)]
        )

    routing.SetArcCostEvaluatorOfAllVehicles(callback(arc))
    horizon = int(step.sum(axis=1).max() * (n + 1)) + 1
    routing.AddDimension(callback(step), 0, horizon, True, "time")
    routing.GetDimensionOrDie("time").SetGlobalSpanCostCoefficient(round(problem.time_weight * WEIGHT_SCALE))
    if _limited(problem):
        limit = math.floor(float(problem.energy_limit[0]) * SCALE)
        routing.AddDimension(callback(spend), 0, limit, True, "energy")
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    left = max(1.0, time_limit_s - (time.perf_counter() - began))
    params.time_limit.seconds = int(left)
    params.time_limit.nanos = int((left % 1) * 1e9)
    solution = routing.SolveWithParameters(params)
    if solution is None:
        return None
    tours = []
    for v in range(vehicles):
        index, tour = solution.Value(routing.NextVar(routing.Start(v))), []
        while not routing.IsEnd(index):
            tour.append(manager.IndexToNode(index))
            index = solution.Value(routing.NextVar(index))
        tours.append(tour)
    return evaluate(problem, tours, time.perf_counter() - began, exact=True)


def solve_pyvrp(problem: AllocationProblem, time_limit_s: float, seed: int = 0) -> PeerPlan | None:
    """PyVRP's hybrid genetic search: exact for one agent, a sum-of-durations proxy for several."""
    import pyvrp  # optional: the [bench] extra
    from pyvrp.stop import MaxRuntime

    began = time.perf_counter()
    energy, times = _matrices(problem)
    n = problem.n_tasks
    model = pyvrp.Model()
    locations = [model.add_location(0.0, 0.0) for _ in range(n + 1)]  # costs come from the edges
    model.add_depot(locations[n])
    for i in range(n):
        model.add_client(locations[i])
    model.add_vehicle_type(
        int(problem.fleet[0]),
        max_distance=math.floor(float(problem.energy_limit[0]) * SCALE) if _limited(problem) else 2**62,
        unit_distance_cost=round(problem.energy_weight * WEIGHT_SCALE),
        unit_duration_cost=round(problem.time_weight * WEIGHT_SCALE),
    )
    distance = np.ceil(energy * SCALE).astype(np.int64).tolist()
    duration = np.ceil(times * SCALE).astype(np.int64).tolist()
    for a in range(n + 1):
        for b in range(n + 1):
            model.add_edge(locations[a], locations[b], distance[a][b], duration[a][b])
    left = max(0.5, time_limit_s - (time.perf_counter() - began))
    result = model.solve(MaxRuntime(left), seed=seed, display=False)
    if not result.best.is_feasible():
        return None
    tours = [[a.idx for a in route if a.is_client()] for route in result.best.routes()]
    return evaluate(problem, tours, time.perf_counter() - began, exact=int(problem.fleet[0]) == 1)


PEERS = {"ortools": solve_ortools, "pyvrp": solve_pyvrp}
