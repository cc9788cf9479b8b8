"""Property tests: no bound ever exceeds the brute-force optimum, on random small instances.

One agent type, one capability each agent holds once, tasks needing one or two agents, random task
times, positions, fleets and weights. The brute force tries every team of exactly the needed size for
every task and every visiting order of every agent (a larger team only adds energy and waiting, so
these plans hold an optimum). Each bound must stay at or below the least energy, the least makespan
and the least objective it finds: the visit floor's two parts, the energy floor, the makespan floor,
and the bound `solve_allocation` reports.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from capreq.allocate import AllocationProblem, check_plan, solve_allocation
from capreq.allocate._bounds import energy_floor, floor_parts, flow_bound, make_bounds, makespan_floor
from capreq.allocate._plans import over_energy, schedule
from capreq.allocate._teams import preprocess

FAST = settings(max_examples=20, deadline=None)


@st.composite
def problems(draw: st.DrawFn) -> AllocationProblem:
    """2-4 tasks, 1-3 agents, each task needing 1 or (with 2+ agents) 2 of them."""
    n_tasks, agents = draw(st.integers(2, 4)), draw(st.integers(1, 3))
    need = [draw(st.integers(1, min(2, agents))) for _ in range(n_tasks)]
    if sum(need) > 5:  # keeps the brute force to a few thousand plans
        need = [1] * n_tasks
    points = np.array([[draw(st.integers(0, 20)), draw(st.integers(0, 20))] for _ in range(n_tasks)], float)
    nodes = np.vstack([points, [[10.0, 10.0], [10.0, 10.0]]])
    dist = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)
    stay = np.array([[draw(st.integers(0, 5)) for _ in range(n_tasks)]], float)
    battery = draw(st.sampled_from([1e9, 3.0 * float(dist[n_tasks, :n_tasks].max()) + 1.0]))
    return AllocationProblem(
        capabilities=np.ones((1, 1)),
        requirements=np.array([need], float),
        fleet=np.array([agents]),
        travel_time=dist[None],
        task_time=stay,
        travel_energy=dist[None],
        energy_limit=np.array([battery]),
        energy_weight=draw(st.sampled_from([0.0, 1.0, 2.0])),
        time_weight=draw(st.sampled_from([0.0, 1.0, 3.0])),
    )


def brute_force(problem: AllocationProblem) -> tuple[float, float, float]:
    """(least energy, least makespan, least objective) over every feasible plan of minimal teams."""
    n, agents = problem.n_tasks, int(problem.fleet[0])
    need = problem.requirements[0].astype(int)
    best = [math.inf, math.inf, math.inf]
    for teams in itertools.product(*[itertools.combinations(range(agents), int(r)) for r in need]):
        visits = [[i for i in range(n) if a in teams[i]] for a in range(agents)]
        for orders in itertools.product(*[itertools.permutations(v) for v in visits]):
            routes = [(0, [problem.start, *o, problem.terminal]) for o in orders if o]
            try:
                plan = schedule(problem, routes)
            except ValueError:  # two agents' orders wait on each other: no plan
                continue
            if not over_energy(problem, plan):
                best = [
                    min(b, v) for b, v in zip(best, (plan.energy, plan.makespan, plan.objective), strict=True)
                ]
    return best[0], best[1], best[2]


def at_most(bound: float, optimum: float) -> bool:
    """bound <= optimum up to rounding."""
    return bound <= optimum * (1 + 1e-7) + 1e-7


@FAST
@given(problem=problems())
def test_the_floors_never_exceed_the_brute_force_optimum(problem: AllocationProblem) -> None:
    energy, makespan, objective = brute_force(problem)
    if not math.isfinite(objective):
        return  # the battery serves no plan; the floors promise nothing then
    pre = preprocess(problem)
    floor_energy, floor_makespan = floor_parts(problem, pre)
    assert at_most(floor_energy, energy) and at_most(floor_makespan, makespan)
    assert at_most(energy_floor(problem, pre), energy)
    assert at_most(makespan_floor(problem, make_bounds(problem, pre, None)), makespan)
    weighted = problem.energy_weight * floor_energy + problem.time_weight * floor_makespan
    assert at_most(weighted, objective)
    flow = flow_bound(problem, pre, floor_makespan, 5.0)
    assert flow is not None and at_most(flow.bound, objective)
    assert at_most(flow.energy * problem.energy_weight, objective)


@settings(max_examples=8, deadline=None)
@given(problem=problems())
def test_the_reported_bound_never_exceeds_the_brute_force_optimum(problem: AllocationProblem) -> None:
    _, _, objective = brute_force(problem)
    if not math.isfinite(objective):
        return
    result = solve_allocation(problem, time_limit_s=5.0)
    assert result.has_plan and check_plan(problem, result) == []
    assert at_most(result.bound, objective)
    assert result.objective >= objective * (1 - 1e-7) - 1e-7  # no plan beats the brute force


@settings(max_examples=60, deadline=None)
@given(problem=problems())
def test_the_flow_bound_with_its_island_cuts_never_exceeds_the_brute_force_optimum(
    problem: AllocationProblem,
) -> None:
    _, _, objective = brute_force(problem)
    if not math.isfinite(objective):
        return
    pre = preprocess(problem)
    found = flow_bound(problem, pre, floor_parts(problem, pre)[1], 5.0)
    assert found is not None and at_most(found.bound, objective)
