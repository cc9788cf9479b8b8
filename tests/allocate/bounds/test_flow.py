"""The type-flow bound on known answers: at most the optimum, never below the visit floor there."""

from __future__ import annotations

import numpy as np

from capreq.allocate import AllocationProblem, solve_allocation
from capreq.allocate._bounds import floor_parts, flow_bound
from capreq.allocate._teams import preprocess


def two_types() -> AllocationProblem:
    """The docs' example: a scout and a lifter type, three tasks, one of them needing both."""
    places = np.array([[10.0, 0.0], [0.0, 10.0], [10.0, 10.0], [0.0, 0.0], [0.0, 0.0]])
    dist = np.linalg.norm(places[:, None] - places[None, :], axis=-1)
    speed, per_m = np.array([1.0, 0.5]), np.array([1.0, 2.0])
    return AllocationProblem(
        capabilities=[[1.0, 0.5], [0.0, 1.0]],
        requirements=[[1.0, 0.0, 1.0], [0.0, 2.0, 1.0]],
        fleet=[2, 2],
        travel_time=dist[None] / speed[:, None, None],
        task_time=[[20.0, 30.0, 25.0], [20.0, 30.0, 25.0]],
        travel_energy=dist[None] * per_m[:, None, None],
        energy_limit=[100.0, 100.0],
        max_team_size=3,
    )


def test_the_flow_bound_lies_between_the_visit_floor_and_the_optimum() -> None:
    problem = two_types()
    pre = preprocess(problem)
    energy, makespan = floor_parts(problem, pre)
    found = flow_bound(problem, pre, makespan, 5.0)
    optimum = solve_allocation(problem, time_limit_s=10)
    assert optimum.status == "optimal"
    assert found is not None
    assert energy + makespan - 1e-6 <= found.bound <= optimum.objective + 1e-6
    assert found.energy <= optimum.energy + 1e-6  # the LP's flow costs no more than the plan's legs


def test_a_deadline_no_plan_keeps_leaves_the_flow_without_a_bound() -> None:
    one = np.array([[[0.0, 10.0, 10.0], [10.0, 0.0, 0.0], [10.0, 0.0, 0.0]]])
    deadline = AllocationProblem([[1.0]], [[2.0]], [3], one, [[5.0]], one, [100.0], horizon_s=20.0)
    # the task cannot start before 10 s and its agents are back at 25 s at the earliest
    assert flow_bound(deadline, preprocess(deadline), 0.0, 5.0) is None
