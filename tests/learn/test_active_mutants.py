"""Known answers for the active sampler's parts (capreq.learn._active): the grid index, dominance
on one task's lattice, the split scores, the queries' picks, the batch rules, tell's checks and
what predict returns. Spaces of two or three agent types, counted by hand.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from capreq.errors import DataError, NotFittedError
from capreq.learn._active import (
    IMPLIED,
    QUERIES,
    SPLIT_QUERIES,
    TENTATIVE,
    TOLD,
    UNKNOWN,
    ActiveSampler,
    _GridIndex,
    _TaskLattice,
)
from capreq.space import TeamSpace


def _sampler(spaces: list[TeamSpace], **options: Any) -> ActiveSampler:
    """One capability every type may hold and every task may need."""
    k = spaces[0].n_types
    return ActiveSampler(spaces, np.ones((1, k), bool), np.ones((1, len(spaces)), bool), **options)


class _FakeSpace:
    """Stands in for the version space where only the scores' arithmetic is under test."""

    def __init__(self, p: np.ndarray | None = None, margin: np.ndarray | None = None) -> None:
        empty = np.zeros(0)
        self.p = empty if p is None else p
        self.margin = empty if margin is None else margin

    def p_valid(self, task: int) -> np.ndarray:
        return self.p

    def centre_margin(self, task: int) -> np.ndarray:
        return self.margin


def test_states_and_queries_are_the_documented_ones():
    assert (UNKNOWN, TOLD, IMPLIED, TENTATIVE) == (0, 1, 2, 3)
    assert QUERIES == ("proportional", "disagreement", "range", "centre")
    assert SPLIT_QUERIES == ("range", "centre")


def test_grid_index_numbers_every_team_and_refuses_the_rest():
    space = TeamSpace((2, 0, 1))  # type 1 never appears
    teams = space.enumerate()
    lattice = _TaskLattice(space)
    assert lattice.axes.tolist() == [0, 2]
    assert lattice.shape == (3, 2)
    index = lattice.index
    for i, team in enumerate(teams):
        assert index.get(team.tolist()) == i
        assert index[tuple(team.tolist())] == i
    assert index.strides.tolist() == [2, 1]
    assert index.get([1, 1, 0]) is None  # a type outside the space
    assert index.get([3, 0, 0]) is None  # beyond the grid
    assert index.get([-1, 0, 1]) is None  # a negative count
    assert index.get([0, 0, 2]) is None
    assert index.get([0, 0, 0]) is None  # on the grid, not a team (the empty team)
    assert index.get([1, 0]) is None  # wrong length
    with pytest.raises(KeyError):
        index[(0, 0, 0)]


def test_grid_index_of_a_capped_space_skips_the_cells_without_a_team():
    space = TeamSpace((2, 2), max_team_size=2)
    teams = space.enumerate()
    index = _GridIndex(teams, np.array([0, 1]), (3, 3))
    assert index.get([2, 2]) is None and index.get([1, 2]) is None
    assert [index.get(t) for t in teams.tolist()] == list(range(len(teams)))


def test_imply_labels_by_dominance_from_certain_labels_only():
    lattice = _TaskLattice(TeamSpace((2, 2)))
    teams = lattice.teams.tolist()
    valid_at, invalid_at, tentative_at = teams.index([1, 1]), teams.index([1, 0]), teams.index([0, 2])
    lattice.state[valid_at], lattice.label[valid_at] = TOLD, True
    lattice.state[invalid_at], lattice.label[invalid_at] = TOLD, False
    lattice.state[tentative_at], lattice.label[tentative_at] = TENTATIVE, False
    lattice.imply()
    state = dict(zip(map(tuple, teams), lattice.state.tolist(), strict=True))
    label = dict(zip(map(tuple, teams), lattice.label.tolist(), strict=True))
    for team in [(1, 2), (2, 1), (2, 2)]:
        assert state[team] == IMPLIED and label[team] is True
    assert state[(1, 1)] == TOLD and label[(1, 1)] is True
    assert state[(1, 0)] == TOLD and label[(1, 0)] is False
    # a tentative label implies nothing, and nothing implies it here
    for team in [(0, 1), (2, 0), (0, 2)]:
        assert state[team] in (UNKNOWN, TENTATIVE)
    assert state[(0, 2)] == TENTATIVE
    assert lattice.undecided().tolist() == [s in (UNKNOWN, TENTATIVE) for s in lattice.state.tolist()]


def test_imply_overwrites_a_tentative_label_that_dominance_decides():
    lattice = _TaskLattice(TeamSpace((2, 2)))
    teams = lattice.teams.tolist()
    low, high = teams.index([0, 1]), teams.index([2, 2])
    lattice.state[low], lattice.label[low] = TOLD, True
    lattice.state[high], lattice.label[high] = TENTATIVE, False
    lattice.imply()
    assert lattice.state[high] == IMPLIED and lattice.label[high]


def test_imply_below_an_invalid_team_and_names_a_contradiction():
    lattice = _TaskLattice(TeamSpace((2, 2)))
    teams = lattice.teams.tolist()
    top = teams.index([2, 1])
    lattice.state[top], lattice.label[top] = TOLD, False
    lattice.imply()
    below = {tuple(t) for t, s in zip(teams, lattice.state, strict=True) if s == IMPLIED}
    assert below == {(0, 1), (1, 0), (1, 1), (2, 0)}
    assert not lattice.label[lattice.state == IMPLIED].any()
    low = teams.index([0, 1])
    lattice.state[low], lattice.label[low] = TOLD, True
    with pytest.raises(DataError, match=r"at team \[0, 1\]"):
        lattice.imply()


def test_split_scores_count_undecided_teams_above_and_below():
    lattice = _TaskLattice(TeamSpace((2, 2)))
    teams = [tuple(t) for t in lattice.teams.tolist()]
    expected = {(0, 1): 1, (1, 0): 1, (2, 2): 1, (1, 1): 3, (0, 2): 2, (2, 0): 2, (1, 2): 2, (2, 1): 2}
    assert dict(zip(teams, lattice.split_scores().tolist(), strict=True)) == expected
    # decided teams score 0 and no longer count for the others
    lattice.state[teams.index((2, 2))] = TOLD
    lattice.state[teams.index((0, 1))] = IMPLIED
    lattice.state[teams.index((1, 0))] = TENTATIVE  # tentative: still undecided
    scores = dict(zip(teams, lattice.split_scores().tolist(), strict=True))
    assert scores[(2, 2)] == 0 and scores[(0, 1)] == 0
    assert scores[(1, 0)] == 1
    assert scores[(1, 1)] == 2  # above: (1, 1), (1, 2), (2, 1); below: (1, 0), (1, 1)
    assert scores[(1, 2)] == 1 and scores[(2, 1)] == 1  # (2, 2) above them no longer counts
    assert scores[(0, 2)] == 1  # below it only itself now: (0, 1) is implied


def test_construction_checks_name_what_disagrees():
    space = TeamSpace((2, 2))
    with pytest.raises(DataError, match="one space per task"):
        ActiveSampler([space], np.ones((1, 2), bool), np.ones((1, 2), bool)).ask(1)
    with pytest.raises(DataError, match="one row per capability"):
        ActiveSampler([space], np.ones((2, 2), bool), np.ones((1, 1), bool)).ask(1)
    with pytest.raises(DataError, match="every space must have 3 agent types"):
        ActiveSampler([space], np.ones((1, 3), bool), np.ones((1, 1), bool)).ask(1)
    with pytest.raises(DataError, match="query must be one of proportional, disagreement, range, centre"):
        _sampler([space], query="greedy").ask(1)
    with pytest.raises(DataError, match=r"n must be >= 1, got 0"):
        _sampler([space]).ask(0)
    # the checks run before anything is built: the options are stored as given
    sampler = _sampler([space], seed=7, query="range", use_negatives=False, learner_options={"alpha_b": 1})
    assert (sampler.seed, sampler.query, sampler.use_negatives) == (7, "range", False)
    assert sampler.learner_options == {"alpha_b": 1}


def test_tell_checks_lengths_tasks_teams_and_changed_labels():
    sampler = _sampler([TeamSpace((2, 2)), TeamSpace((2, 2))])
    with pytest.raises(DataError, match="2 tasks, 1 labels, 2 certain flags"):
        sampler.tell([0, 1], [[1, 1], [1, 1]], [True])
    with pytest.raises(DataError, match="1 certain flags"):
        sampler.tell([0, 1], [[1, 1], [1, 1]], [True, True], [True])
    with pytest.raises(DataError, match=r"task index 2 out of range \(0\.\.1\)"):
        sampler.tell([2], [[1, 1]], [True])
    with pytest.raises(DataError, match="task index -1 out of range"):
        sampler.tell([-1], [[1, 1]], [True])
    with pytest.raises(DataError, match=r"team \[3, 0\] is not in the space of task 1"):
        sampler.tell([1], [[3, 0]], [True])
    assert sampler.tell([1], [[1, 1]], [True]) is sampler
    with pytest.raises(DataError, match=r"team \[1, 1\] of task 1 was told True before"):
        sampler.tell([1], [[1, 1]], [False])
    # the same label again, or an uncertain one, is accepted
    sampler.tell([1], [[1, 1]], [True])
    sampler.tell([1], [[1, 1]], [False], [False])
    assert sampler._tasks[1].state[sampler._tasks[1].index[(1, 1)]] == TENTATIVE


def test_counts_and_done_follow_the_states():
    sampler = _sampler([TeamSpace((3,))])
    assert (sampler.n_told_, sampler.n_implied_, sampler.done_) == (0, 0, False)
    sampler.tell([0], [[2]], [True], [False])
    assert (sampler.n_told_, sampler.n_implied_, sampler.done_) == (1, 0, False)
    sampler.tell([0], [[2]], [True])
    # [3] is above a valid team; [1] is decided by nothing yet
    assert (sampler.n_told_, sampler.n_implied_, sampler.done_) == (1, 1, False)
    sampler.tell([0], [[1]], [False])
    assert (sampler.n_told_, sampler.n_implied_, sampler.done_) == (2, 1, True)
    assert sampler.implied_masks()[0].tolist() == [False, False, True]


def test_ask_returns_tentative_teams_first_then_spreads_over_tasks():
    sampler = _sampler([TeamSpace((3, 3)), TeamSpace((3, 3))], seed=0)
    sampler.tell([1, 1], [[0, 1], [3, 3]], [False, True], [False, False])
    tasks, teams = sampler.ask(1)
    assert tasks.tolist() == [1] and teams.tolist() == [[0, 1]]
    tasks, teams = sampler.ask(2)
    assert tasks.tolist() == [1, 1] and teams.tolist() == [[0, 1], [3, 3]]
    tasks, teams = sampler.ask(6)
    assert tasks.dtype == np.int64 and teams.dtype == np.int64 and teams.shape == (6, 2)
    assert teams[:2].tolist() == [[0, 1], [3, 3]]
    # the two tasks are equally undecided: the four others alternate, task 0 first
    assert tasks.tolist() == [1, 1, 0, 1, 0, 1]


def test_ask_gives_the_more_undecided_task_more_teams():
    small, large = TeamSpace((1, 1)), TeamSpace((4, 4))
    tasks, _ = _sampler([small, large], seed=0).ask(4)
    assert sorted(tasks.tolist()).count(1) >= 3


def test_a_batch_is_an_antichain_until_only_comparable_teams_are_left():
    sampler = _sampler([TeamSpace((3,))], seed=0, query="range")
    tasks, teams = sampler.ask(5)  # a chain of 3 teams: each batch member blocks the rest
    assert tasks.tolist() == [0, 0, 0]
    assert sorted(teams[:, 0].tolist()) == [1, 2, 3]
    sampler = _sampler([TeamSpace((2, 2))], seed=0, query="range")
    _, teams = sampler.ask(2)
    a, b = teams
    assert not (np.all(a >= b) or np.all(a <= b))


def test_ask_never_returns_decided_teams_and_stops_when_none_are_left():
    sampler = _sampler([TeamSpace((3,))], seed=0)
    sampler.tell([0], [[2]], [True])
    tasks, teams = sampler.ask(3)
    assert teams.tolist() == [[1]] and tasks.tolist() == [0]
    sampler.tell([0], [[1]], [False])
    tasks, teams = sampler.ask(3)
    assert tasks.shape == (0,) and teams.shape == (0, 1)


def test_proportional_and_disagreement_scores_are_the_smaller_share():
    sampler = _sampler([TeamSpace((1, 1))])
    sampler._lattices()
    sampler._space = _FakeSpace(p=np.array([0.0, 0.25, 0.5, 1.0]))
    np.testing.assert_allclose(sampler._scores(0), [0.0, 0.25, 0.5, 0.0])


def test_centre_scores_scale_the_margin_by_the_largest_finite_one_at_least_1():
    sampler = _sampler([TeamSpace((1, 1))], query="centre")
    sampler._lattices()
    sampler._space = _FakeSpace(margin=np.array([-0.5, 0.25, np.nan, 2.0, np.inf]))
    np.testing.assert_allclose(sampler._scores(0), [0.75, 0.875, 0.5, 0.0, 0.5])
    sampler._space = _FakeSpace(margin=np.array([0.0, 0.0, np.nan]))  # no finite scale: 1
    np.testing.assert_allclose(sampler._scores(0), [1.0, 1.0, 0.5])
    # the scale is at least 1: margins under 1 are not stretched
    sampler._space = _FakeSpace(margin=np.array([0.25, -0.125]))
    np.testing.assert_allclose(sampler._scores(0), [0.75, 0.875])


def test_disagreement_picks_uniformly_among_open_teams_at_or_above_the_median():
    sampler = _sampler([TeamSpace((1, 1))], query="disagreement", seed=5)
    sampler._lattices()
    score = np.array([0.1, 0.2, 0.3, 0.4])
    picked = {sampler._pick(score, None, np.ones(4, bool)) for _ in range(60)}
    assert picked == {2, 3}
    picked = {sampler._pick(score, None, np.array([True, True, True, False])) for _ in range(60)}
    assert picked == {1, 2}  # the median of the open teams' scores, 0.2, is included


def test_range_picks_the_highest_score_then_the_better_split_then_at_random():
    sampler = _sampler([TeamSpace((1, 1))], query="range", seed=2)
    sampler._lattices()
    score = np.array([0.5, 0.5, 0.5 - 1e-13, 0.2, 0.9])
    open_ = np.array([True, True, True, True, False])
    assert {sampler._pick(score, None, open_) for _ in range(60)} == {0, 1, 2}
    split = np.array([1, 3, 3, 9, 9])
    assert {sampler._pick(score, split, open_) for _ in range(60)} == {1, 2}
    assert {sampler._pick(np.array([0.5, 0.4999]), None, np.ones(2, bool)) for _ in range(20)} == {0}


def test_the_seed_decides_the_draws():
    space = TeamSpace((4, 4))
    first = _sampler([space], seed=3).ask(3)[1].tolist()
    assert _sampler([space], seed=3).ask(3)[1].tolist() == first
    others = {tuple(map(tuple, _sampler([space], seed=s).ask(3)[1].tolist())) for s in range(6)}
    assert len(others) > 1


def test_training_set_and_implied_labels_task_by_task():
    sampler = _sampler([TeamSpace((3,)), TeamSpace((3,))])
    assert sampler.training_set()[0].shape == (0, 1)
    none = sampler.implied_labels()
    assert none[0].shape == (0, 1) and none[1].dtype == np.int64 and none[2].dtype == bool
    sampler.tell([1, 0, 1], [[1], [2], [3]], [False, True, True], [True, True, False])
    teams, tasks, valid = sampler.training_set()
    assert teams.tolist() == [[2], [1], [3]]
    assert tasks.tolist() == [0, 1, 1] and tasks.dtype == np.int64
    assert valid.tolist() == [True, False, True]
    teams, tasks, valid = sampler.implied_labels()
    assert teams.tolist() == [[3]] and tasks.tolist() == [0] and valid.tolist() == [True]
    assert tasks.dtype == np.int64 and valid.dtype == bool


def test_predict_before_any_label_is_refused_and_then_reads_told_implied_learned():
    space = TeamSpace((3, 3))
    sampler = _sampler([space, space])
    with pytest.raises(NotFittedError, match="call tell first"):
        sampler.predict(np.array([[1, 1]]), np.array([0]))
    # only invalid labels: no learner; told and implied labels, everything else invalid
    sampler.tell([0], [[2, 2]], [False])
    assert sampler.learner_ is None
    assert sampler.predict(np.array([[2, 2], [1, 1], [3, 3]]), np.array([0, 0, 0])).tolist() == [False] * 3
    # a valid team in task 0: task 1, with none, stays invalid away from its told labels
    sampler.tell([0, 1], [[3, 0], [0, 3]], [True, False], [True, False])
    learner = sampler.learner_
    assert learner is not None
    assert sampler._has_valid.tolist() == [True, False]
    assert sampler._fit_mask.tolist() == [[True, False]]
    out = sampler.predict(np.array([[3, 0], [3, 3], [0, 3], [3, 3], [9, 9]]), np.array([0, 0, 1, 1, 0]))
    assert out[:4].tolist() == [True, True, False, False]
    # a team outside the space: the learned model says, here valid (above a valid team)
    assert bool(out[4]) == bool(learner.predict(np.array([[9, 9]]), np.array([0]))[0])


def test_the_learner_is_refitted_only_after_a_tell():
    sampler = _sampler([TeamSpace((3, 3))], learner_options={"use_negatives": False})
    sampler.tell([0], [[2, 2]], [True])
    first = sampler.learner_
    assert first is not None and sampler.learner_ is first
    assert first.use_negatives is False
    sampler.tell([0], [[1, 0]], [False])
    assert sampler.learner_ is not first


def test_use_negatives_reaches_the_learner_unless_the_options_say_otherwise():
    sampler = _sampler([TeamSpace((3, 3))], use_negatives=False)
    sampler.tell([0], [[2, 2]], [True])
    assert sampler.learner_.use_negatives is False
    sampler = _sampler([TeamSpace((3, 3))])
    sampler.tell([0], [[2, 2]], [True])
    assert sampler.learner_.use_negatives is True


def test_tell_implies_by_the_version_space_beyond_dominance():
    # one capability over two types, a team needs a . y >= b: valid (2, 0) and (0, 2), invalid (1, 0)
    # and (0, 1) imply (1, 1)? no model decides it, but (2, 1) and (1, 2) are above valid teams
    sampler = _sampler([TeamSpace((2, 2))])
    sampler.tell([0, 0], [[2, 0], [0, 1]], [True, False])
    lattice = sampler._tasks[0]
    implied = {tuple(t) for t in lattice.teams[lattice.state == IMPLIED].tolist()}
    assert {(2, 1), (2, 2)} <= implied
    assert lattice.label[lattice.index[(2, 1)]] and not lattice.label[lattice.index[(0, 1)]]
    # (1, 0): below (2, 0) valid, not implied by dominance; the version space may decide it only if
    # every consistent model agrees, which here they do not (a = (1, 0), b = 1 makes it valid)
    assert lattice.state[lattice.index[(1, 0)]] == UNKNOWN


def test_predict_returns_bools_checks_lengths_and_takes_float_indices():
    """The output is a bool array; teams and tasks of different lengths are refused; float task
    indices and float counts (as a table read back may hold them) are read as integers."""
    space = TeamSpace((3, 3))
    sampler = _sampler([space, space])
    with pytest.raises(NotFittedError, match=r"^ActiveSampler has no labels yet: call tell first$"):
        sampler.predict(np.array([[1, 1]]), np.array([0]))
    sampler.tell([0, 1], [[2, 2], [1, 1]], [False, False])
    out = sampler.predict(np.array([[2, 2], [1, 1]]), np.array([0, 1]))
    assert out.dtype == bool and out.tolist() == [False, False]
    with pytest.raises(ValueError):
        sampler.predict(np.array([[2, 2], [1, 1]]), np.array([0]))
    floats = sampler.predict(np.array([[2.0, 2.0], [1.0, 1.0]]), np.array([0.0, 1.0]))
    assert floats.dtype == bool and floats.tolist() == [False, False]
