"""check_plan: every rule it states, broken by a hand-made plan and reported by name; solver plans
pass and the same plans with one random corruption fail."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from capreq.allocate import AllocationProblem, AllocationResult, check_plan, solve_allocation
from capreq.allocate._plans import REL, route_energy
from tests.allocate.helpers import line_problem

S, U = 2, 3  # the depots of a two-task problem


def walker_problem(**kw: object) -> AllocationProblem:
    """'near' 10 m and 'far' 20 m east of the depot, each needing one walker (1 m/s, 1 J/m, 5 s stay)."""
    options: dict = {"limit": 100.0, "task_names": ("near", "far"), "agent_types": ("walker",), **kw}
    options.setdefault("capability_names", ("legs",))
    need = options.pop("need", [1.0, 1.0])
    return line_problem([10.0, 20.0], need, options.pop("fleet", [2]), [1.0], [1.0], **options)


def chain_plan(**kw: object) -> AllocationResult:
    """One walker: s -> near (10 s, stays 5) -> far (25 s, stays 5) -> u at 50 s; 40 J, objective 90."""
    plan = AllocationResult(
        "optimal", 90.0, 90.0, 0.0, 0.0, np.array([[1, 1]]), [(0, [S, 0, 1, U])], np.array([10.0, 25.0]), 50.0
    )
    plan.energy = 40.0
    return dataclasses.replace(plan, **kw)


def pair_plan(**kw: object) -> AllocationResult:
    """Two walkers to near and back: start 10 s, back at 25 s; 40 J, objective 65."""
    routes = [(0, [S, 0, U]), (0, [S, 0, U])]
    plan = AllocationResult(
        "optimal", 65.0, 65.0, 0.0, 0.0, np.array([[2, 0]]), routes, np.array([10.0, np.nan]), 25.0
    )
    return dataclasses.replace(plan, energy=40.0, **kw)


def test_the_hand_computed_plans_pass() -> None:
    """The chain and the pair are valid: every bound is met with equality somewhere (no slack)."""
    assert check_plan(walker_problem(), chain_plan()) == []
    tight = walker_problem(need=[2.0, 0.0], cap=2, horizon_s=25.0, limit=20.0)
    assert check_plan(tight, pair_plan()) == []
    assert (
        check_plan(
            dataclasses.replace(tight, energy_model="type", energy_limit=np.array([40.0])), pair_plan()
        )
        == []
    )


def test_a_solver_agrees_with_the_hand_computed_chain() -> None:
    """The optimum of the one-walker problem is the chain computed by hand."""
    result = solve_allocation(walker_problem(fleet=[1]), solver="highs", time_limit_s=20)
    assert result.objective == pytest.approx(90.0, abs=1e-3) and check_plan(walker_problem(), result) == []


@pytest.mark.parametrize(
    ("problem", "plan", "expected"),
    [
        pytest.param(
            walker_problem(need=[2.0, 1.0]),
            chain_plan(),
            ["task near: legs 1 < required 2"],
            id="A y >= b",
        ),
        pytest.param(
            walker_problem(need=[2.0, 0.0], cap=1),
            pair_plan(),
            ["task near: team of 2 exceeds the size cap 1"],
            id="size cap",
        ),
        pytest.param(
            walker_problem(horizon_s=49.0),
            chain_plan(),
            ["makespan 50 s exceeds the horizon 49 s"],
            id="horizon",
        ),
        pytest.param(
            walker_problem(limit=39.0),
            chain_plan(),
            ["route 0 (walker): energy 40 exceeds the agent limit 39"],
            id="agent energy",
        ),
        pytest.param(
            walker_problem(need=[2.0, 0.0], energy_model="type", limit=39.0),
            pair_plan(),
            ["walker: total energy 40 exceeds the type limit 39"],
            id="type energy",
        ),
        pytest.param(
            walker_problem(need=[2.0, 0.0], fleet=[1]),
            pair_plan(),
            ["2 routes of walker but the fleet has 1"],
            id="fleet",
        ),
        pytest.param(
            walker_problem(),
            chain_plan(start_times=np.array([10.0, 24.0])),
            ["route 0 (walker): arrives at far at 25 s, after its time 24 s"],
            id="timing",
        ),
        pytest.param(
            walker_problem(),
            chain_plan(start_times=np.array([10.0, np.nan])),
            [
                "route 0 (walker): arrives at far at 25 s, after its time nan s",
                "route 0 (walker): arrives at u at nan s, after its time 50 s",
                "makespan 50 s is before the last arrival at u (nan s)",
            ],
            id="no start time",
        ),
        pytest.param(
            walker_problem(),
            chain_plan(makespan=49.0, objective=89.0),
            [
                "route 0 (walker): arrives at u at 50 s, after its time 49 s",
                "makespan 49 s is before the last arrival at u (50 s)",
            ],
            id="makespan",
        ),
        pytest.param(
            walker_problem(),
            chain_plan(objective=90.01),
            ["objective 90.01 but the routes give 90"],
            id="objective",
        ),
        pytest.param(
            walker_problem(),
            chain_plan(routes=[(0, [S, 0, U])], objective=70.0),
            ["task far: team says 1 walker, routes bring 0"],
            id="route skips a task",
        ),
        pytest.param(
            walker_problem(),
            chain_plan(teams=np.array([[1, 0]])),
            ["task far: team says 0 walker, routes bring 1", "task far: legs 0 < required 1"],
            id="team misses a visit",
        ),
    ],
)
def test_each_broken_rule_is_reported_by_name(
    problem: AllocationProblem, plan: AllocationResult, expected: list[str]
) -> None:
    """One rule broken, exactly its sentence (no more, no less)."""
    assert check_plan(problem, plan) == expected


@pytest.mark.parametrize(
    ("routes", "expected"),
    [
        ([(0, [S, 0, 1, 0, U])], "route 0: visits a task twice: [2, 0, 1, 0, 3]"),
        ([(0, [S, 0, 5, U])], "route 0: visits a node that is not a task: [2, 0, 5, 3]"),
        ([(0, [S, 0, 1])], "route 0 (walker): must run from s (2) to u (3), got [2, 0, 1]"),
        ([(0, [0, 1, U])], "route 0 (walker): must run from s (2) to u (3), got [0, 1, 3]"),
        ([(0, [S])], "route 0 (walker): must run from s (2) to u (3), got [2]"),
        ([(1, [S, 0, 1, U])], "route 0: unknown agent type 1"),
        ([(-1, [S, 0, 1, U])], "route 0: unknown agent type -1"),
    ],
)
def test_malformed_routes_are_reported_alone(routes: list, expected: str) -> None:
    """A route that is not a walk s -> tasks -> u stops the check there (its times cannot be read)."""
    assert check_plan(walker_problem(), chain_plan(routes=routes)) == [expected]


def test_an_idle_route_and_zero_start_are_valid() -> None:
    """An agent sent straight from s to u is allowed (it costs its leg); a 0 m task starts at 0 s."""
    problem = line_problem([0.0], [1.0], [2], [1.0], [1.0], limit=0.0)
    plan = AllocationResult(
        "optimal", 5.0, 5.0, 0.0, 0.0, np.array([[1]]), [(0, [1, 0, 2]), (0, [1, 2])], np.array([0.0]), 5.0
    )
    assert check_plan(problem, plan) == []


def test_shapes_and_missing_plans_are_named() -> None:
    """Wrong team or start-time shapes, and a result without a plan, give one sentence each."""
    problem = walker_problem()
    assert check_plan(problem, chain_plan(teams=np.array([[1, 1, 0]]))) == [
        "teams has shape (1, 3), expected (1, 2)"
    ]
    assert check_plan(problem, chain_plan(start_times=np.array([10.0]))) == [
        "start_times has shape (1,), expected (2,)"
    ]
    assert check_plan(problem, chain_plan(status="infeasible")) == [
        "result has status 'infeasible' and no plan"
    ]
    assert check_plan(problem, chain_plan(status="feasible")) == []


def tol(value: float) -> float:
    """The checker's tolerance around a value: 1e-5 x max(1, |value|)."""
    return REL * max(1.0, abs(value))


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e6])
def test_tolerances_are_relative_with_a_floor_of_one(scale: float) -> None:
    """Times, energies and the objective within half the tolerance pass, 1.5 times it fail.

    One agent goes `scale` m out at 1 m/s, stays 1 ms and comes back: makespan 2 scale + 1e-3,
    energy 2 scale, objective the makespan (energy weight 0).
    """
    problem = line_problem([scale], [1.0], [1], [1.0], [1.0], stay=1e-3, limit=1e9, energy_weight=0.0)
    makespan, energy = 2 * scale + 1e-3, 2 * scale
    plan = AllocationResult(
        "optimal",
        makespan,
        makespan,
        0.0,
        0.0,
        np.array([[1]]),
        [(0, [1, 0, 2])],
        np.array([scale]),
        makespan,
    )
    assert check_plan(problem, plan) == []

    def issues(problem: AllocationProblem = problem, **change: object) -> list[str]:
        return check_plan(problem, dataclasses.replace(plan, **change))

    for inside, fails in ((0.5, False), (1.5, True)):
        assert bool(issues(start_times=np.array([scale - inside * tol(scale)]))) is fails
        assert bool(issues(makespan=makespan - inside * tol(makespan))) is fails
        assert bool(issues(objective=makespan + inside * tol(makespan))) is fails
        assert bool(issues(objective=makespan - inside * tol(makespan))) is fails
        short = dataclasses.replace(problem, horizon_s=makespan - inside * tol(makespan))
        assert bool(issues(short)) is fails
        for model in ("agent", "type"):
            low = dataclasses.replace(
                problem, energy_model=model, energy_limit=[energy - inside * tol(energy)]
            )
            assert bool(issues(low)) is fails


def test_requirements_have_the_problem_s_slack() -> None:
    """A y >= b - tol: a shortfall within tol passes, beyond it fails."""
    problem = walker_problem(need=[1.0 + 5e-8, 1.0])
    assert check_plan(problem, chain_plan()) == []
    assert check_plan(dataclasses.replace(problem, tol=1e-8), chain_plan()) == [
        "task near: legs 1 < required 1"
    ]


# --- property: solver plans pass, one corruption fails ----------------------------------------------


def random_problem(seed: int) -> AllocationProblem:
    """Two or three tasks in a 20 m square, two agent types with two capabilities, random needs."""
    rng = np.random.default_rng(seed)
    n_tasks = int(rng.integers(2, 4))
    places = [tuple(p) for p in rng.uniform(-20.0, 20.0, size=(n_tasks, 2))]
    problem = line_problem(places, [1.0] * n_tasks, [2, 2], [1.0, 0.5], [1.0, 0.4], limit=400.0, cap=3)
    return dataclasses.replace(
        problem,
        capabilities=np.array([[1.0, 0.0], [0.5, 1.0]]),
        requirements=rng.choice([0.0, 0.5, 1.0, 1.5], size=(2, n_tasks)),
        task_time=rng.uniform(1.0, 10.0, size=(2, n_tasks)),
        energy_model=("agent", "type")[seed % 2],
        horizon_s=300.0,
    )


@pytest.fixture(scope="module")
def solved() -> list[tuple[AllocationProblem, AllocationResult]]:
    """Plans from both formulations on a few random problems (each solves in well under a second)."""
    out = []
    for seed in range(2):
        problem = random_problem(seed)
        for formulation in ("strong", "paper"):
            result = solve_allocation(problem, solver="highs", time_limit_s=20, formulation=formulation)
            assert result.has_plan, (seed, formulation, result.message)
            out.append((problem, result))
    return out


def test_solver_plans_pass(solved: list[tuple[AllocationProblem, AllocationResult]]) -> None:
    """Both formulations' optima pass the checker and agree on the objective."""
    for problem, result in solved:
        assert check_plan(problem, result) == []
    for (_, strong), (_, paper) in zip(solved[::2], solved[1::2], strict=True):
        assert strong.objective == pytest.approx(paper.objective, rel=1e-4)


CORRUPTIONS = (
    "team",
    "repeat",
    "fleet",
    "early",
    "late_u",
    "objective",
    "requirement",
    "cap",
    "horizon",
    "energy",
)


def corrupt(problem: AllocationProblem, plan: AllocationResult, kind: str, pick: int, size: float):
    """One corruption of (problem, plan) that breaks exactly one stated rule."""
    served = [int(i) for i in np.flatnonzero(plan.teams.sum(axis=0) > 0)]
    task = served[pick % len(served)]
    n, (k, path) = pick % len(plan.routes), plan.routes[pick % len(plan.routes)]
    if kind == "team":
        teams = plan.teams.copy()
        teams[pick % problem.n_types, task] += 1
        return problem, dataclasses.replace(plan, teams=teams)
    if kind == "repeat":
        routes = list(plan.routes)
        routes[n] = (k, [*path[:-1], task, task, path[-1]])
        return problem, dataclasses.replace(plan, routes=routes)
    if kind == "fleet":
        return problem, dataclasses.replace(
            plan, routes=[*plan.routes] + [(k, [problem.start, problem.terminal])] * 3
        )
    if kind == "early":
        start = plan.start_times.copy()
        start[task] = -size
        return problem, dataclasses.replace(plan, start_times=start)
    if kind == "late_u":
        return problem, dataclasses.replace(plan, makespan=plan.makespan * (1 - size / 10) - 1.0)
    if kind == "objective":
        return problem, dataclasses.replace(plan, objective=plan.objective * (1 + size / 100) + 0.01)
    if kind == "requirement":
        need = problem.requirements.copy()
        need[pick % need.shape[0], task] = (
            problem.capabilities[pick % need.shape[0]] @ plan.teams[:, task] + size
        )
        return dataclasses.replace(problem, requirements=need), plan
    if kind == "cap":  # corrupt() is only asked for a cap when some team has two agents or more
        return dataclasses.replace(problem, max_team_size=int(plan.teams.sum(axis=0).max()) - 1), plan
    if kind == "horizon":
        return dataclasses.replace(problem, horizon_s=plan.makespan * (1 - size / 10) - 1.0), plan
    worst = max(route_energy(problem, k, p) for k, p in plan.routes)
    limit = np.full(problem.n_types, max(0.0, worst * (1 - size / 10) - 1.0))
    return dataclasses.replace(problem, energy_limit=limit), plan


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    which=st.integers(0, 3),
    kind=st.sampled_from(CORRUPTIONS),
    pick=st.integers(0, 20),
    size=st.floats(0.01, 5.0),
)
def test_one_corruption_fails_the_check(solved, which: int, kind: str, pick: int, size: float) -> None:
    """Whatever is corrupted, the checker says so."""
    problem, plan = solved[which]
    if kind == "cap" and plan.teams.sum(axis=0).max() < 2:
        kind = "team"  # every team has one agent: no smaller cap exists
    bad_problem, bad_plan = corrupt(problem, plan, kind, pick, size)
    assert check_plan(bad_problem, bad_plan) != [], kind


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
