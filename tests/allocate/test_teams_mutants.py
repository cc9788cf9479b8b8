"""The teams' preprocessing on tiny known-answer problems: reach, minimal teams, bounds, shortfalls.

Each test pins one rule of `capreq.allocate._teams` that a one-line bug would change (mutation
testing, docs/development.md): the energy reach at its limit, the listed minimal teams and their
order, the per-type bounds, the listing limit, the smallest team of the MILP, and the words and
numbers of the unservable-task error.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from capreq.allocate import AllocationProblem
from capreq.allocate import _teams as teams_module
from capreq.allocate._teams import _best_single, _minimal_rows, _shortest, _triangle, preprocess
from capreq.errors import DataError, InfeasibleError


def _problem(
    capabilities: list[list[float]],
    needs: list[list[float]],
    fleet: list[int],
    per_m: list[float] | None = None,
    limit: list[float] | None = None,
    **kw: object,
) -> AllocationProblem:
    """Tasks 10 m, 20 m, ... out on a line from the depot (at 0); speed 1 m/s, stay 5 s."""
    n_tasks, n_types = len(needs[0]), len(fleet)
    places = np.array([10.0 * (i + 1) for i in range(n_tasks)] + [0.0, 0.0])
    dist = np.abs(places[:, None] - places[None, :])
    per_m = per_m or [1.0] * n_types
    return AllocationProblem(
        capabilities=np.array(capabilities, float),
        requirements=np.array(needs, float),
        fleet=np.array(fleet),
        travel_time=np.repeat(dist[None], n_types, axis=0),
        task_time=np.full((n_types, n_tasks), 5.0),
        travel_energy=dist[None] * np.array(per_m)[:, None, None],
        energy_limit=np.array(limit or [1e3] * n_types, float),
        **kw,  # type: ignore[arg-type]
    )


def test_preprocess_lists_the_minimal_teams_in_size_order_and_bounds_them() -> None:
    # type 0 holds 1, type 1 holds 2; task 0 needs 2, task 1 needs 4
    pre = preprocess(_problem([[1.0, 2.0]], [[2.0, 4.0]], fleet=[3, 2]))
    assert pre.team_set and pre.upward_closed and pre.exact_minimal
    assert [t.tolist() for t in pre.teams] == [[[0, 1], [2, 0]], [[0, 2], [2, 1]]]
    assert pre.teams[0].dtype == np.int64
    assert pre.team_ub.tolist() == [[2, 2], [1, 2]]  # (K, M): the most a minimal team holds
    assert pre.team_ub.dtype == np.int64
    assert pre.reach.tolist() == [[True, True], [True, True]]
    assert pre.time_sp[0, 2, 1] == 20.0 and pre.energy_sp[1, 0, 3] == 10.0
    assert pre.chain_floors == {}


def test_the_size_cap_drops_larger_teams_but_keeps_teams_at_the_cap() -> None:
    pre = preprocess(_problem([[1.0, 2.0]], [[2.0, 4.0]], fleet=[3, 2], max_team_size=2))
    assert [t.tolist() for t in pre.teams] == [[[0, 1], [2, 0]], [[0, 2]]]
    assert pre.team_ub.tolist() == [[2, 0], [1, 2]]


def test_a_type_reaches_a_task_at_exactly_its_energy_limit_and_not_beyond() -> None:
    # type 1 spends 2 per metre: task 0 (10 m) costs 40 there and back, task 1 (20 m) 80
    problem = _problem([[1.0, 1.0]], [[1.0, 1.0]], fleet=[1, 1], per_m=[1.0, 2.0], limit=[40.0, 40.0])
    pre = preprocess(problem)
    assert pre.reach.tolist() == [[True, True], [True, False]]
    assert [t.tolist() for t in pre.teams] == [[[0, 1], [1, 0]], [[1, 0]]]
    assert pre.team_ub.tolist() == [[1, 1], [1, 0]]


def test_a_type_with_no_agents_reaches_nothing() -> None:
    pre = preprocess(_problem([[1.0, 1.0]], [[1.0]], fleet=[0, 1]))
    assert pre.reach.tolist() == [[False], [True]]
    assert [t.tolist() for t in pre.teams] == [[[0, 1]]]


def test_a_team_policy_filters_the_listed_teams_before_the_minimal_ones_are_kept() -> None:
    def no_lone_type_1(grid: np.ndarray, task: int) -> np.ndarray:
        return (grid[:, 1] == 0) | (grid[:, 0] >= 1)

    problem = _problem([[1.0, 2.0]], [[2.0]], fleet=[3, 2], team_filter=no_lone_type_1)
    pre = preprocess(problem)
    assert [t.tolist() for t in pre.teams] == [[[1, 1], [2, 0]]]


def test_teams_are_listed_up_to_the_limit_and_found_by_the_milp_beyond(monkeypatch) -> None:
    problem = _problem([[1.0, 2.0]], [[2.0, 4.0]], fleet=[3, 2])  # 4 x 3 = 12 team vectors per task
    monkeypatch.setattr(teams_module, "MAX_ENUMERATED", 12)
    assert preprocess(problem).team_set
    monkeypatch.setattr(teams_module, "MAX_ENUMERATED", 11)
    pre = preprocess(problem)
    assert not pre.team_set and pre.exact_minimal
    assert [t.tolist() for t in pre.teams] == [[[0, 1]], [[0, 2]]]  # one smallest team each
    assert pre.team_ub.tolist() == [[3, 3], [2, 2]]  # the per-type caps, not the teams' maximum


def test_the_listing_limit_is_two_hundred_thousand_team_vectors() -> None:
    # 3 x 163 x 409 = 200_001 team vectors: one too many to list
    problem = _problem([[1.0, 1.0, 1.0]], [[1.0]], fleet=[2, 162, 408])
    pre = preprocess(problem)
    assert not pre.team_set
    assert pre.teams[0].sum() == 1


def test_a_team_policy_refuses_a_team_space_too_large_to_list(monkeypatch) -> None:
    monkeypatch.setattr(teams_module, "MAX_ENUMERATED", 5)
    problem = _problem([[1.0, 2.0]], [[2.0]], fleet=[3, 2], team_filter=lambda grid, task: grid[:, 0] >= 0)
    with pytest.raises(DataError, match="a team policy needs every minimal team listed"):
        preprocess(problem)


def test_a_negative_capability_gets_one_smallest_team_by_the_milp_within_the_size_cap() -> None:
    # type 1 takes away half a unit: teams are not closed upwards, so none is listed
    problem = _problem([[1.0, -0.5], [0.0, 1.0]], [[1.5], [1.0]], fleet=[3, 2])
    pre = preprocess(problem)
    assert not pre.upward_closed and not pre.exact_minimal and not pre.team_set
    assert [t.tolist() for t in pre.teams] == [[[2, 1]]]
    assert pre.team_ub.tolist() == [[3], [2]]
    with pytest.raises(InfeasibleError, match="task 'task0': no team within the fleet and size cap 2"):
        preprocess(_problem([[1.0, -0.5], [0.0, 1.0]], [[1.5], [1.0]], fleet=[3, 2], max_team_size=2))


def test_an_unservable_task_names_the_capability_its_need_and_the_best_team() -> None:
    # task 1 needs 4; type 1 (2 per metre) cannot reach it, type 0 has 3 agents of 1 each
    problem = _problem(
        [[0.0, 0.0], [1.0, 2.0]], [[0.0, 0.0], [2.0, 4.0]], fleet=[3, 2], per_m=[1.0, 2.0], limit=[60.0] * 2
    )
    with pytest.raises(InfeasibleError) as caught:
        preprocess(problem)
    assert str(caught.value) == (
        "task 'task1': no team within the fleet and no size cap can serve it; it falls short on "
        "capability1 (needs 4, best team reaches 3); types that cannot reach it within their "
        "energy limit: ['type1']"
    )


def test_a_task_no_team_serves_though_each_need_alone_is_met_says_so() -> None:
    problem = _problem([[1.0, 0.0], [0.0, 1.0]], [[1.0], [1.0]], fleet=[1, 1], max_team_size=1)
    with pytest.raises(InfeasibleError) as caught:
        preprocess(problem)
    assert str(caught.value) == (
        "task 'task0': no team within the fleet and size cap 1 meets all its requirements at once "
        "(each capability alone is reachable)"
    )


def test_the_best_single_capability_is_greedy_within_caps_and_size() -> None:
    problem = _problem([[1.0, 2.0]], [[1.0]], fleet=[3, 1])
    assert _best_single(problem, 0, np.array([3, 1]), None) == 5.0
    assert _best_single(problem, 0, np.array([3, 1]), 2) == 3.0
    assert _best_single(problem, 0, np.array([0, 0]), None) == 0.0
    # levels: the 1st type-0 agent adds 3, the 2nd 1; each type-1 agent adds 2
    levels = np.array([[[3.0, 1.0], [2.0, 2.0]]])
    leveled = _problem([[3.0, 2.0]], [[1.0]], fleet=[2, 2], levels=levels)
    assert _best_single(leveled, 0, np.array([2, 2]), 3) == 7.0
    assert _best_single(leveled, 0, np.array([2, 2]), None) == 8.0


def test_shortest_paths_take_the_cheaper_detour() -> None:
    weights = np.array([[[0.0, 5.0, 1.0], [5.0, 0.0, 1.0], [1.0, 1.0, 0.0]]])
    assert _shortest(weights)[0].tolist() == [[0.0, 2.0, 1.0], [2.0, 0.0, 1.0], [1.0, 1.0, 0.0]]
    assert weights[0, 0, 1] == 5.0  # the input is left as it was


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(0, 9), min_size=2 * 16, max_size=2 * 16))
def test_shortest_paths_match_every_path_tried(values: list[int]) -> None:
    weights = np.array(values, float).reshape(2, 4, 4)
    best = weights.copy()
    for k, i, j in itertools.product(range(2), range(4), range(4)):
        for middle in itertools.chain.from_iterable(itertools.permutations(range(4), r) for r in range(1, 4)):
            path = [i, *middle, j]
            best[k, i, j] = min(best[k, i, j], sum(weights[k, a, b] for a, b in itertools.pairwise(path)))
    assert np.array_equal(_shortest(weights), best)


def _line(places: list[float]) -> np.ndarray:
    """(1, N, N) distances between points on a line."""
    at = np.array(places)
    return np.abs(at[:, None] - at[None, :])[None]


def test_the_triangle_test_allows_ties_and_rounding_but_not_a_shortcut() -> None:
    line = _line([1000.0, 2000.0, 0.0, 0.0])  # two tasks, s, u: s -> task 1 ties s -> task 0 -> task 1
    assert _triangle(line, None) and _triangle(line, np.zeros((1, 2)))
    nudged = line.copy()
    nudged[0, 2, 1] += 5e-4  # within TOL * (1 + 2000)
    assert _triangle(nudged, None)
    nudged[0, 2, 1] += 2e-3
    assert not _triangle(nudged, None)


def test_the_triangle_test_adds_the_stay_at_a_task_but_not_at_a_depot() -> None:
    # one task 1 s from both depots, which are 10 s apart: s -> task -> u is a shortcut unless the
    # stay at the task costs more than 8 s
    weights = np.array([[[0.0, 1.0, 1.0], [1.0, 0.0, 10.0], [1.0, 10.0, 0.0]]])
    assert not _triangle(weights, None)
    assert not _triangle(weights, np.array([[5.0]]))
    assert _triangle(weights, np.array([[20.0]]))
    # task 0 -> s -> task 1 (2 s) beats the direct 2.5 s leg: a depot takes no stay
    via_depot = _line([0.0, 2.0, 1.0, 100.0])
    via_depot[0, 0, 1] = via_depot[0, 1, 0] = 2.5
    assert not _triangle(via_depot, np.full((1, 2), 1e6))


@settings(max_examples=60, deadline=None)
@given(st.sets(st.tuples(st.integers(0, 3), st.integers(0, 3), st.integers(0, 2)), max_size=20))
def test_minimal_rows_are_exactly_the_rows_no_other_row_lies_below(rows: set[tuple[int, ...]]) -> None:
    valid = np.array(sorted(rows), dtype=np.int64).reshape(-1, 3)
    kept = _minimal_rows(valid)
    expected = [
        r for r in valid.tolist() if not any(o != r and all(np.less_equal(o, r)) for o in valid.tolist())
    ]
    assert sorted(kept.tolist()) == sorted(expected)
    assert list(kept.sum(axis=1)) == sorted(kept.sum(axis=1))  # smallest teams first


def test_the_milp_keeps_each_type_within_its_cap_and_counts_whole_agents(monkeypatch) -> None:
    monkeypatch.setattr(teams_module, "MAX_ENUMERATED", 0)  # every task goes to the MILP
    # type 1 would serve alone but cannot reach the task: three agents of type 0 it is
    far = _problem([[1.0, 3.0]], [[3.0]], fleet=[3, 1], per_m=[1.0, 10.0], limit=[100.0, 100.0])
    assert [t.tolist() for t in preprocess(far).teams] == [[[3, 0]]]
    # one agent holds 3 and the task needs 1: a third of an agent is no team
    assert [t.tolist() for t in preprocess(_problem([[3.0, 0.0]], [[1.0]], fleet=[1, 1])).teams] == [[[1, 0]]]


def test_the_milp_counts_the_levels_a_team_reaches(monkeypatch) -> None:
    monkeypatch.setattr(teams_module, "MAX_ENUMERATED", 0)
    # type 0's agents add 3, 1, 1; type 1's add 2, 2: two agents reach 5 only as one of each
    levels = np.array([[[3.0, 1.0, 1.0], [2.0, 2.0, 2.0]]])
    problem = _problem([[3.0, 2.0]], [[5.0]], fleet=[3, 2], levels=levels, max_team_size=2)
    assert [t.tolist() for t in preprocess(problem).teams] == [[[1, 1]]]


def test_a_shortfall_names_every_capability_short_within_the_size_cap() -> None:
    # both capabilities need 3; a team of two reaches 2 of each (three types: C differs from K)
    problem = _problem([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0]], [[3.0], [3.0]], fleet=[2, 2, 1], max_team_size=2)
    with pytest.raises(InfeasibleError) as caught:
        preprocess(problem)
    assert str(caught.value) == (
        "task 'task0': no team within the fleet and size cap 2 can serve it; it falls short on "
        "capability0 (needs 3, best team reaches 2), capability1 (needs 3, best team reaches 2)"
    )


def test_a_need_met_within_tol_is_no_shortfall_and_only_agents_that_exist_are_named() -> None:
    # capability 0: one agent reaches 1 = 1.5 - tol (met); capability 1: nobody reaches 2
    problem = _problem(
        [[1.0, 1.0, 1.0], [0.0, 0.0, 1.0]],
        [[1.5], [2.0]],
        fleet=[1, 0, 1],
        per_m=[1.0, 1.0, 10.0],
        limit=[100.0] * 3,
        tol=0.5,
        max_team_size=1,
    )
    with pytest.raises(InfeasibleError) as caught:
        preprocess(problem)
    assert str(caught.value) == (
        "task 'task0': no team within the fleet and size cap 1 can serve it; it falls short on "
        "capability1 (needs 2, best team reaches 0); types that cannot reach it within their "
        "energy limit: ['type2']"
    )


def test_the_best_single_capability_follows_three_levels() -> None:
    levels = np.array([[[4.0, 2.0, 1.0], [3.0, 3.0, 3.0]]])
    problem = _problem([[4.0, 3.0]], [[1.0]], fleet=[3, 1], levels=levels)
    assert _best_single(problem, 0, np.array([3, 1]), 2) == 7.0  # 4, then type 1's 3
    assert _best_single(problem, 0, np.array([3, 1]), None) == 10.0  # 4 + 3 + 2 + 1
