"""The team-assignment bound against brute force on team instances, and the proofs it gives."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from capreq.allocate import AllocationProblem, check_plan, solve_allocation
from capreq.allocate._bounds import assignment_bound, floor_parts
from capreq.allocate._plans import over_energy, schedule
from capreq.allocate._teams import preprocess
from capreq.status import SolverStatus
from tests.allocate.helpers import line_problem


def _team_instance(
    seed: int, fleet: list[int], limit: float, energy_model: str = "agent"
) -> AllocationProblem:
    """Three tasks in a 20 x 20 m square that need teams: a scout (sense 1, lift 0.5), a lifter (lift 1)."""
    rng = np.random.default_rng(seed)
    places = np.vstack([rng.uniform(0.0, 20.0, size=(3, 2)), [[10.0, 0.0], [10.0, 0.0]]])
    dist = np.linalg.norm(places[:, None] - places[None, :], axis=-1)
    kinds = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 1.5]])  # sense, lift per kind
    needs = kinds[rng.integers(0, len(kinds), size=3)].T
    speed, per_m = np.array([1.0, 0.5]), np.array([1.0, 2.0])
    return AllocationProblem(
        capabilities=[[1.0, 0.0], [0.5, 1.0]],
        requirements=needs,
        fleet=fleet,
        travel_time=dist[None] / speed[:, None, None],
        task_time=rng.uniform(5.0, 30.0, size=(2, 3)),
        travel_energy=dist[None] * per_m[:, None, None],
        energy_limit=[limit, limit],
        max_team_size=3,
        energy_model=energy_model,
    )


def _brute_force(problem: AllocationProblem) -> float:
    """The optimum over every ordered subset of tasks for every agent (inf when no plan exists)."""
    agents = [k for k, n in enumerate(problem.fleet) for _ in range(int(n))]
    tasks = range(problem.n_tasks)
    orders = [
        p
        for r in range(problem.n_tasks + 1)
        for c in itertools.combinations(tasks, r)
        for p in itertools.permutations(c)
    ]
    best = math.inf
    for pick in itertools.product(orders, repeat=len(agents)):
        teams = np.zeros((problem.n_types, problem.n_tasks))
        for k, order in zip(agents, pick, strict=True):
            teams[k, list(order)] += 1
        if not all(problem.team_valid(teams[:, i], i) for i in tasks):
            continue
        routes = [(k, [problem.start, *o, problem.terminal]) for k, o in zip(agents, pick, strict=True) if o]
        try:
            plan = schedule(problem, routes)
        except ValueError:  # two agents would wait on each other
            continue
        if problem.energy_model == "agent" and over_energy(problem, plan):
            continue
        if problem.energy_model == "type":
            totals = np.zeros(problem.n_types)
            np.add.at(totals, plan.route_types, plan.agent_energy)
            if np.any(totals > problem.energy_limit * (1 + 1e-9)):
                continue
        if problem.horizon_s is not None and plan.makespan > problem.horizon_s * (1 + 1e-9):
            continue
        best = min(best, plan.objective)
    return best


CASES = [
    (0, [1, 2], 1e3, "agent"),
    (1, [2, 1], 1e3, "agent"),
    (2, [1, 2], 60.0, "agent"),
    (3, [1, 2], 150.0, "type"),
]


@pytest.mark.parametrize(("seed", "fleet", "limit", "energy_model"), CASES)
def test_assignment_bound_never_passes_the_brute_force_optimum(
    seed: int, fleet: list[int], limit: float, energy_model: str
) -> None:
    problem = _team_instance(seed, fleet, limit, energy_model)
    optimum = _brute_force(problem)
    assert np.isfinite(optimum)
    pre = preprocess(problem)
    found = assignment_bound(problem, pre, 5.0)
    assert found is not None and found.state == SolverStatus.OPTIMAL
    assert found.bound <= optimum * (1 + 1e-9) + 1e-9
    result = solve_allocation(problem, time_limit_s=5)
    assert check_plan(problem, result) == []
    assert result.bound <= optimum * (1 + 1e-6) + 1e-6 <= result.objective * (1 + 1e-6) + 2e-6


def test_assignment_bound_sees_the_work_of_one_type() -> None:
    """Only the two lifters lift: four visits are their work; the floor spreads it over all 6 agents."""
    problem = line_problem(
        [10.0, -10.0, 20.0, -20.0],
        [1.0, 1.0, 1.0, 1.0],
        [4, 2],
        [1.0, 1.0],
        [1.0, 1.0],
        stay=60.0,
        capability=np.array([[0.0, 1.0]]),
    )
    pre = preprocess(problem)
    energy, makespan = floor_parts(problem, pre)
    found = assignment_bound(problem, pre, 5.0)
    assert found is not None and found.makespan >= 4 * 60.0 / 2
    assert found.bound > problem.energy_weight * energy + problem.time_weight * makespan + 30.0
    result = solve_allocation(problem, time_limit_s=10)
    assert check_plan(problem, result) == [] and found.bound <= result.objective * (1 + 1e-9)


def test_forced_visits_over_the_batteries_are_proved_infeasible() -> None:
    """One rover, two tasks each within its battery alone: the proof names the type, battery and tasks."""
    places = np.array([[10.0, 0.0], [-10.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    dist = np.linalg.norm(places[:, None] - places[None, :], axis=-1)
    problem = AllocationProblem(
        [[1.0]], [[1.0, 1.0]], [1], dist[None], [[1.0, 1.0]], dist[None], [25.0], agent_types=("rover",)
    )
    result = solve_allocation(problem, time_limit_s=10)
    assert result.status == SolverStatus.INFEASIBLE and result.info.feasibility == "infeasible"
    assert "energy limit of rover (25)" in result.message and "task0 x1, task1 x1" in result.message
    assert result.info.diagnosis == [
        "rover: a battery of at least 30.0 or at least 2 agents (necessary, not sufficient)"
    ]
    assert result.solve_seconds < 10  # proved before any search; not a timing target


def test_a_deadline_no_team_choice_keeps_is_proved() -> None:
    """Only lifters lift; a deadline below a single team's earliest start plus tail has no plan."""
    problem = dataclasses.replace(_team_instance(0, [1, 2], 1e3), horizon_s=5.0)
    found = assignment_bound(problem, preprocess(problem), 5.0)
    assert found is not None and found.state == SolverStatus.INFEASIBLE
    assert "horizon_s = 5 s" in found.proof
    assert "a deadline of at least" in found.diagnosis[0]
    least = float(found.diagnosis[0].split("at least ")[1].split(" s")[0])
    assert least > 5.0 and found.bound == np.inf
    assert _brute_force(problem) == math.inf


def test_a_bound_above_the_floor_stays_below_brute_force() -> None:
    """Where the assignment bound is strictly higher than the floor, brute force still tops it."""
    problem = line_problem(
        [10.0, -10.0, 20.0],
        [1.0, 1.0, 1.0],
        [1, 2],
        [1.0, 1.0],
        [1.0, 1.0],
        stay=60.0,
        capability=np.array([[0.0, 1.0]]),
    )
    pre = preprocess(problem)
    energy, makespan = floor_parts(problem, pre)
    found = assignment_bound(problem, pre, 5.0)
    assert found is not None
    assert problem.energy_weight * energy + problem.time_weight * makespan + 1.0 < found.bound
    assert found.bound <= _brute_force(problem) * (1 + 1e-9)
