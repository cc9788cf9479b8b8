"""Configurations and the exact cut separation of the type-flow LP, on known answers and brute force."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from capreq.allocate import AllocationProblem, solve_allocation
from capreq.allocate._bounds import floor_parts, flow_bound
from capreq.allocate._bounds._configurations import make_pricer
from capreq.allocate._bounds._min_cut import violated_sets
from capreq.allocate._teams import preprocess


def three_pairs(stay: float = 100.0) -> AllocationProblem:
    """Three tasks at one place 10 m from the depot, each needing two of five agents of one type.

    Any two can run at once (4 of 5 agents), never all three: the tasks are in progress for at least
    1.5 * stay, more than the work row's 6 * stay / 5 (and no two tasks conflict, so no chain).
    """
    places = np.array([[10.0, 0.0], [10.0, 0.0], [10.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    dist = np.linalg.norm(places[:, None] - places[None], axis=-1)[None]
    return AllocationProblem(
        capabilities=[[1.0]],
        requirements=[[2.0, 2.0, 2.0]],
        fleet=[5],
        travel_time=dist,
        task_time=[[stay, stay, stay]],
        travel_energy=dist,
        energy_limit=[1e6],
        energy_weight=0.0,
        time_weight=1.0,
    )


def test_configurations_see_that_three_pairs_never_run_at_once() -> None:
    problem = three_pairs()
    pre = preprocess(problem)
    found = flow_bound(problem, pre, floor_parts(problem, pre)[1], 10.0)
    optimum = solve_allocation(problem, time_limit_s=20.0)
    assert optimum.status == "optimal"
    assert found is not None
    # 10 s out, 1.5 * 100 s of tasks in progress, 10 s back (the work row alone gives 6 * 100 / 5)
    assert found.bound >= 170.0 - 1e-4
    assert found.bound <= optimum.objective + 1e-6  # the optimum: 10 + 2 * 100 + 10 = 220
    assert optimum.objective == pytest.approx(220.0)


def test_the_pricer_finds_the_heaviest_configuration_as_brute_force_does() -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        fleet = rng.integers(1, 4, size=2)
        teams = [rng.integers(0, 3, size=(int(rng.integers(1, 3)), 2)) for _ in range(4)]
        teams = [np.maximum(t, [[1, 0]]) for t in teams]  # every team holds someone
        teams = [t[np.all(t <= fleet, axis=1)] for t in teams]
        problem = AllocationProblem(
            capabilities=np.eye(2), requirements=np.ones((2, 4)), fleet=fleet,
            travel_time=np.zeros((2, 6, 6)), task_time=rng.uniform(1, 9, (2, 4)),
            travel_energy=np.zeros((2, 6, 6)), energy_limit=[1.0, 1.0],
        )  # fmt: skip
        pre = preprocess(problem)
        pre.teams = teams
        choices = [(i, n) for i in range(4) for n in range(len(teams[i]))]
        pricer = make_pricer(problem, pre, choices)
        assert pricer is not None
        weight = rng.normal(size=len(choices))
        best = max(
            (sum(weight[c] for c in pick), pick)
            for r in range(len(choices) + 1)
            for pick in itertools.combinations(range(len(choices)), r)
            if len({choices[c][0] for c in pick}) == len(pick)
            and np.all(sum((pricer.usage[c] for c in pick), np.zeros(2, int)) <= fleet)
        )
        found = pricer.best(weight)
        value = float(weight[found[0]].sum()) if found else 0.0
        assert value == pytest.approx(max(best[0], 0.0))


def _brute_violations(arcs: np.ndarray, flow: np.ndarray, visits: np.ndarray, m: int) -> set[tuple[int, int]]:
    """(type, sink) pairs for which some set S of tasks holding the sink gets too little flow."""
    out = set()
    for k in range(visits.shape[0]):
        for r in range(1, m + 1):
            for members in itertools.combinations(range(m), r):
                inside = np.zeros(m + 2, bool)
                inside[list(members)] = True
                entering = (arcs[:, 0] == k) & ~inside[arcs[:, 1]] & inside[arcs[:, 2]]
                for t in members:
                    if flow[entering].sum() < visits[k, t] - 1e-3:
                        out.add((k, t))
    return out


def test_the_cut_separation_finds_a_violated_set_exactly_when_one_exists() -> None:
    rng = np.random.default_rng(3)
    m, s = 4, 4
    arcs = np.array(
        [(k, i, j) for k in range(2) for i in [s, *range(m)] for j in [*range(m), m + 1] if i != j]
    )
    index = {(int(k), int(i), int(j)): a for a, (k, i, j) in enumerate(arcs)}
    for _ in range(40):
        flow = np.zeros(len(arcs))  # conserved at tasks, as the LP's: paths s -> u and cycles
        for k in range(2):
            for walk in range(int(rng.integers(1, 5))):
                stops = [int(t) for t in rng.permutation(m)[: int(rng.integers(2, m + 1))]]
                ends = [*stops, stops[0]] if walk % 2 else [s, *stops, m + 1]
                amount = float(rng.integers(1, 3)) / 2.0
                for i, j in itertools.pairwise(ends):
                    flow[index[k, i, j]] += amount
        visits = np.zeros((2, m))
        np.add.at(visits, (arcs[:, 0], np.minimum(arcs[:, 2], m - 1)), np.where(arcs[:, 2] < m, flow, 0.0))
        expected = _brute_violations(arcs, flow, visits, m)
        found = violated_sets(arcs, flow, visits, s, m + 2)
        for k, t, members in found:  # every reported set is violated, for its sink
            inside = np.zeros(m + 2, bool)
            inside[members] = True
            entering = (arcs[:, 0] == k) & ~inside[arcs[:, 1]] & inside[arcs[:, 2]]
            assert t in members and flow[entering].sum() < visits[k, t] - 1e-4
        assert {k for k, _ in expected} == {k for k, _, _ in found}  # a type with a violation gets a cut


@pytest.mark.parametrize("seed", range(6))
def test_the_flow_bound_stays_below_proved_optima_of_two_type_teams(seed: int) -> None:
    rng = np.random.default_rng(seed)
    places = np.vstack([rng.uniform(0, 20, (3, 2)), [[10.0, 0.0], [10.0, 0.0]]])
    dist = np.linalg.norm(places[:, None] - places[None], axis=-1)
    speed, per_m = np.array([1.0, 0.5]), np.array([1.0, 2.0])
    problem = AllocationProblem(
        capabilities=[[1.0, 0.5], [0.0, 1.0]],
        requirements=np.vstack([rng.integers(1, 3, 3), rng.integers(0, 3, 3)]).astype(float),
        fleet=[2, 2],
        travel_time=dist[None] / speed[:, None, None],
        task_time=np.repeat(rng.uniform(5, 30, (1, 3)), 2, axis=0),
        travel_energy=dist[None] * per_m[:, None, None],
        energy_limit=[200.0, 200.0],
        max_team_size=3,
    )
    optimum = solve_allocation(problem, time_limit_s=20.0)
    assert optimum.status == "optimal"
    pre = preprocess(problem)
    found = flow_bound(problem, pre, floor_parts(problem, pre)[1], 5.0)
    assert found is not None and found.bound <= optimum.objective * (1 + 1e-7) + 1e-7
