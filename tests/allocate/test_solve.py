"""Allocation: tiny known-answer problems on every installed solver, infeasibility, checker, decoding."""

from __future__ import annotations

import dataclasses
import graphlib
import itertools

import numpy as np
import pytest

from capreq.allocate import AllocationProblem, check_plan, solve_allocation
from capreq.allocate._bounds import energy_floor
from capreq.allocate._exact import energy_lower_bound
from capreq.allocate._plans import decompose_flow, schedule
from capreq.allocate._problem import AllocationResult
from capreq.allocate._search import heuristic_plan
from capreq.allocate._solve_info import SolveInfo
from capreq.allocate._teams import preprocess
from capreq.bench.allocate import random_instance
from capreq.errors import DataError, InfeasibleError
from tests.allocate.helpers import SOLVERS, line_problem


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("formulation", ["strong", "paper"])
def test_one_task_needs_two_agents(solver: str, formulation: str) -> None:
    """Two agents ride 10 m out and back (energy 40), task 5 s: makespan 25, objective 65."""
    problem = line_problem([10.0], [2.0], [3], [1.0], [1.0])
    result = solve_allocation(problem, solver=solver, time_limit_s=20, formulation=formulation)
    assert result.status == "optimal"
    assert result.teams.tolist() == [[2]]
    assert result.makespan == pytest.approx(25.0, abs=1e-3)
    assert result.objective == pytest.approx(65.0, abs=1e-2)
    assert sorted(r for _, r in result.routes) == [[1, 0, 2], [1, 0, 2]]
    assert check_plan(problem, result) == []


@pytest.mark.parametrize("solver", SOLVERS)
def test_one_agent_chains_two_tasks(solver: str) -> None:
    """One agent: s -> 10 m -> 20 m -> u (or the mirror order, a tie); energy 40, makespan
    10+5+10+5+20 = 50, objective 90."""
    problem = line_problem([10.0, 20.0], [1.0, 1.0], [1], [1.0], [1.0])
    result = solve_allocation(problem, solver=solver, time_limit_s=20)
    assert result.status == "optimal"
    assert result.routes in ([(0, [2, 0, 1, 3])], [(0, [2, 1, 0, 3])])
    expected = [10.0, 25.0] if result.routes[0][1][1] == 0 else [35.0, 20.0]
    assert result.start_times.tolist() == pytest.approx(expected, abs=1e-3)
    assert result.makespan == pytest.approx(50.0, abs=1e-3)
    assert result.objective == pytest.approx(90.0, abs=1e-2)


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize(("time_weight", "expected"), [(0.01, 0), (100.0, 1)])
def test_weights_pick_slow_cheap_or_fast_costly(solver: str, time_weight: float, expected: int) -> None:
    """Type 0 is slow and frugal, type 1 fast and hungry: C_t decides which one goes."""
    problem = line_problem([10.0], [1.0], [1, 1], [0.5, 2.0], [1.0, 3.0], time_weight=time_weight)
    result = solve_allocation(problem, solver=solver, time_limit_s=20)
    assert result.status == "optimal"
    assert result.teams[:, 0].tolist() == [1 - expected, expected]


@pytest.mark.parametrize("solver", SOLVERS)
def test_per_agent_energy_splits_the_work(solver: str) -> None:
    """Chaining both tasks costs 34.1 but a battery holds 30: two agents go (energy 40)."""
    problem = line_problem(
        [(10.0, 0.0), (0.0, 10.0)], [1.0, 1.0], [2], [1.0], [1.0], limit=30.0, time_weight=0.0
    )
    result = solve_allocation(problem, solver=solver, time_limit_s=20)
    assert result.status == "optimal"
    assert len(result.routes) == 2
    assert result.energy == pytest.approx(40.0, abs=1e-3)
    typed = dataclasses.replace(problem, energy_model="type", energy_limit=np.array([100.0]))
    chained = solve_allocation(typed, solver=solver, time_limit_s=20)
    assert chained.energy == pytest.approx(20.0 + 200**0.5, abs=1e-3)
    assert check_plan(typed, chained) == [] and check_plan(problem, chained) != []


@pytest.mark.parametrize("solver", SOLVERS)
def test_zero_cost_instance_has_no_phantom_cycles(solver: str) -> None:
    """All times and energies zero: objective 0, and every task is still served from the depot."""
    problem = line_problem([0.0, 0.0, 0.0], [1.0, 1.0, 2.0], [2], [1.0], [0.0], stay=0.0)
    result = solve_allocation(problem, solver=solver, time_limit_s=20)
    assert result.has_plan and result.objective == pytest.approx(0.0, abs=1e-2)
    assert result.teams.tolist() == [[1, 1, 2]]
    assert check_plan(problem, result) == []


def test_unservable_task_is_named_with_its_capability() -> None:
    """Needs 3 agents, fleet 2: named before any solve, with the capability it falls short on."""
    problem = line_problem(
        [10.0], [3.0], [2], [1.0], [1.0], capability_names=("lift",), task_names=("heavy",)
    )
    with pytest.raises(InfeasibleError, match=r"'heavy'.*lift \(needs 3, best team reaches 2\)"):
        solve_allocation(problem)


def test_size_cap_shortfall_is_named() -> None:
    """Fleet 4 but cap 2: the cap is what binds."""
    problem = line_problem([10.0], [3.0], [4], [1.0], [1.0], cap=2)
    with pytest.raises(InfeasibleError, match="size cap 2"):
        solve_allocation(problem)


def test_joint_energy_infeasibility_names_the_energy_limit() -> None:
    """One agent, two tasks each reachable alone but not both on one battery."""
    problem = line_problem([10.0, -10.0], [1.0, 1.0], [1], [1.0], [1.0], limit=25.0, agent_types=("rover",))
    result = solve_allocation(problem, solver="cbc", time_limit_s=10)
    assert result.status == "infeasible"
    assert "energy limit" in result.message and "rover" in result.message


def test_deadline_infeasibility_names_the_horizon() -> None:
    """A deadline shorter than any way to serve both tasks with one agent."""
    problem = line_problem([10.0, -10.0], [1.0, 1.0], [1], [1.0], [1.0], horizon_s=30.0)
    result = solve_allocation(problem, solver="cbc", time_limit_s=10)
    assert result.status == "infeasible"
    assert "horizon_s = 30" in result.message


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("travel_time", np.zeros((1, 4, 4)), "travel_time must have shape"),
        ("task_time", -np.ones((1, 1)), "task_time must be non-negative"),
        ("fleet", np.array([1.5]), "fleet must be non-negative integers"),
        ("requirements", np.ones((2, 1)), "capability rows"),
    ],
)
def test_bad_input_is_named(field: str, value: np.ndarray, match: str) -> None:
    """Shapes that disagree, negative times and fractional fleets raise DataError naming the field."""
    base = line_problem([10.0], [1.0], [1], [1.0], [1.0])
    with pytest.raises(DataError, match=match):
        dataclasses.replace(base, **{field: value})


def test_checker_catches_broken_plans() -> None:
    """Each hand-made fault is reported: team, route end, timing, energy, objective, fleet."""
    problem = line_problem([10.0, 20.0], [1.0, 1.0], [1], [1.0], [1.0], limit=45.0)
    good = solve_allocation(problem, solver="cbc", time_limit_s=10)
    assert check_plan(problem, good) == []
    faults = {
        "team": dataclasses.replace(good, teams=np.array([[0, 1]])),
        "must run from s": dataclasses.replace(good, routes=[(0, [2, 0, 1])]),
        "arrives at": dataclasses.replace(good, start_times=np.array([5.0, 25.0])),
        "objective": dataclasses.replace(good, objective=good.objective + 1),
        "fleet has 1": dataclasses.replace(good, routes=[(0, [2, 0, 3]), (0, [2, 1, 3])]),
    }
    for needle, broken in faults.items():
        assert any(needle in issue for issue in check_plan(problem, broken)), needle
    tight = dataclasses.replace(problem, energy_limit=np.array([35.0]))
    assert any("energy" in issue for issue in check_plan(tight, good))


def test_decode_round_trip() -> None:
    """Routes -> integer flow -> decomposed routes carry the same flow, teams and energy."""
    problem = line_problem([10.0, 20.0, 30.0], [1.0, 2.0, 1.0], [3], [1.0], [1.0])

    def as_flow(routes: list) -> np.ndarray:
        flow = np.zeros((1, 5, 5))
        for k, path in routes:
            for a, b in itertools.pairwise(path):
                flow[k, a, b] += 1
        return flow

    routes = [(0, [3, 0, 1, 4]), (0, [3, 1, 2, 4])]
    decoded = decompose_flow(problem, as_flow(routes))
    assert len(decoded) == 2 and all(p[0] == 3 and p[-1] == 4 for _, p in decoded)
    assert np.array_equal(as_flow(decoded), as_flow(routes))
    before, after = schedule(problem, routes), schedule(problem, decoded)
    assert np.array_equal(before.teams, after.teams) and after.energy == pytest.approx(before.energy)
    single = [(0, [3, 2, 0, 4])]
    assert decompose_flow(problem, as_flow(single)) == single


def test_heuristic_plan_passes_the_checker() -> None:
    """The greedy + local-search plan of a 12-task bench instance is sound."""
    problem = random_instance(12, 0)
    plan = heuristic_plan(problem, preprocess(problem), seconds=0.5)
    assert plan is not None
    result = AllocationResult(
        "feasible",
        plan.plan.objective,
        np.nan,
        np.nan,
        0.0,
        plan.plan.teams,
        plan.routes,
        plan.plan.start_times,
        plan.plan.makespan,
        plan.plan.energy,
    )
    assert check_plan(problem, result) == []


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("seed", [0, 1])
def test_paper_and_default_agree_on_small_instances(solver: str, seed: int) -> None:
    """3-task bench instances: both formulations prove the same optimum, and both plans check."""
    problem = random_instance(3, seed)
    strong = solve_allocation(problem, solver=solver, time_limit_s=30)
    paper = solve_allocation(problem, solver=solver, time_limit_s=30, formulation="paper")
    assert strong.status == paper.status == "optimal"
    assert strong.objective == pytest.approx(paper.objective, rel=1e-4)
    assert check_plan(problem, strong) == [] and check_plan(problem, paper) == []


def test_energy_bound_lies_between_the_single_task_floor_and_the_optimal_plan() -> None:
    """The energy-only solve bounds every plan's energy from below, and beats the one-task floor."""
    problem = random_instance(4, 0)
    pre = preprocess(problem)
    info = SolveInfo()
    bound = energy_lower_bound(problem, pre, "highs", 2, 20.0, info)
    best = solve_allocation(problem, time_limit_s=30)
    assert best.status == "optimal"
    assert energy_floor(problem, pre) < bound <= best.energy + 1e-6
    assert info.energy_lower_bound == bound


def test_time_limit_without_solution_returns_heuristic_plan() -> None:
    """A 1 s limit on a 20-task instance still returns a checked plan with status feasible."""
    problem = random_instance(20, 0)
    result = solve_allocation(problem, solver="cbc", time_limit_s=1.0, formulation="paper")
    assert result.status in ("feasible", "optimal")
    assert check_plan(problem, result) == []


def cheapest_routes(problem: AllocationProblem) -> float:
    """Least total energy of one type's agents, by brute force over every route of every agent.

    Each agent takes an ordered subset of the tasks within its battery; the routes together must
    give each task its team (needs are agent counts here) without agents waiting on each other in
    a cycle. Only for tiny instances with time_weight 0 and one capability of 1 per agent.
    """
    s, u, tasks = problem.start, problem.terminal, range(problem.n_tasks)
    routes = [
        [s, *order, u] for k in range(problem.n_tasks + 1) for order in itertools.permutations(tasks, k)
    ]
    energy = {tuple(r): sum(problem.travel_energy[0, a, b] for a, b in itertools.pairwise(r)) for r in routes}
    usable = [r for r in routes if energy[tuple(r)] <= problem.energy_limit[0] * (1 + 1e-9)]
    need = problem.requirements[0]
    best = np.inf
    for combo in itertools.combinations_with_replacement(usable, int(problem.fleet[0])):
        visits = np.zeros(problem.n_tasks)
        for r in combo:
            visits[r[1:-1]] += 1
        if np.any(visits < need) or sum(energy[tuple(r)] for r in combo) >= best:
            continue
        order = graphlib.TopologicalSorter({b: {a} for r in combo for a, b in itertools.pairwise(r[1:-1])})
        try:
            order.prepare()
        except graphlib.CycleError:
            continue
        best = sum(energy[tuple(r)] for r in combo)
    return float(best)


def test_agent_layer_when_the_relaxed_energy_row_is_not_enough() -> None:
    """A fleet of 3 with tight batteries: the type-level flow has no per-agent split, so the agent
    layer is added; its optimum is the cheapest of all ways to route three agents (brute force)."""
    pts = np.array([[-4.768, -4.03], [6.285, -8.162], [2.002, 4.571], [-6.242, -8.897]])
    nodes = np.vstack([pts, [[0.0, 0.0]], [[0.0, 0.0]]])
    dist = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)[None]
    problem = AllocationProblem(
        np.ones((1, 1)),
        np.array([[2.0, 1.0, 1.0, 2.0]]),
        np.array([3]),
        dist,
        np.ones((1, 4)),
        dist,
        np.array([29.07]),
        energy_weight=1.0,
        time_weight=0.0,
    )
    strong = solve_allocation(problem, time_limit_s=30)
    assert strong.info.agent_layer is True
    assert strong.status == "optimal"
    assert strong.objective == pytest.approx(cheapest_routes(problem), abs=2e-2)
    assert check_plan(problem, strong) == []


def test_heuristic_plan_over_the_type_energy_limit_is_not_returned() -> None:
    """The paper's type-level energy on a 4-task instance is infeasible: say so, return no plan."""
    problem = dataclasses.replace(random_instance(4, 0), energy_model="type")
    result = solve_allocation(problem, time_limit_s=10)
    assert result.status == "infeasible" and not result.routes
    assert "energy" in result.message
