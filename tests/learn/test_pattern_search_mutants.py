"""Known answers for the structural pattern search (capreq.learn._pattern_search): supports tried,
support costs, candidate starts, the greedy cover, the errors and the choice between the refit and
the search's own rows. Two or three agent types, teams counted by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

from capreq.errors import DataError
from capreq.learn._pattern import PatternData, reduce_samples
from capreq.learn._pattern_search import (
    ENUMERATED_SUPPORTS,
    GUESS_DISCOUNT,
    PLACEMENT_MARGIN,
    PatternNotLearnableError,
    _cost,
    _evaluate,
    _lazy_greedy,
    _only,
    _small_supports,
    _starts,
    choose_fit,
    infer_patterns,
)
from capreq.status import SolverStatus

# valid iff at least 2 agents of type 0 (the docstring's example)
TEAMS = np.array([[2, 0], [1, 0], [0, 3], [3, 1]])
VALID = np.array([True, False, False, True])


def test_constants_are_the_documented_ones():
    assert (ENUMERATED_SUPPORTS, GUESS_DISCOUNT, PLACEMENT_MARGIN) == (64, 0.5, 1e-3)
    assert issubclass(PatternNotLearnableError, DataError)


def test_small_supports_go_by_size_and_stop_before_the_limit():
    present = np.array([True, False, True, True])
    supports = [np.flatnonzero(s).tolist() for s in _small_supports(present, 64)]
    assert supports == [[0], [2], [3], [0, 2], [0, 3], [2, 3], [0, 2, 3]]
    assert all(s.dtype == bool and len(s) == 4 for s in _small_supports(present, 64))
    # a whole size is added only when it fits: 3 + 3 = 6 fits a limit of 6, not of 5
    assert len(_small_supports(present, 6)) == 6
    assert len(_small_supports(present, 5)) == 3
    assert _small_supports(present, 2) == []
    assert _small_supports(np.zeros(3, bool), 64) == []


def test_only_keeps_one_task_and_empties_the_others():
    data = reduce_samples(
        np.array([[2, 0], [1, 0], [0, 2], [0, 1]]),
        np.array([0, 0, 1, 1]),
        np.array([True, False, True, False]),
        2,
    )
    alone = _only(data, 1)
    assert alone.positives[1].tolist() == [[0, 2]] and alone.negatives[1].tolist() == [[0, 1]]
    assert alone.positives[0].shape == (0, 2) and alone.negatives[0].shape == (0, 2)
    assert alone.positives[0].dtype == np.int64
    assert alone.hopeless is data.hopeless


def test_cost_is_the_cheapest_guess_row_weighting_of_a_support():
    weights = np.array([[0.5, 1.0, 1.0], [1.0, 0.5, 0.5]])
    cost, row = _cost(np.array([False, True, True]), weights)
    assert cost == 1.0 and row.tolist() == [1.0, 0.5, 0.5]
    cost, row = _cost(np.array([True, False, False]), weights)
    assert cost == 0.5 and row.tolist() == [0.5, 1.0, 1.0]
    assert isinstance(cost, float)


def test_starts_are_small_supports_the_present_types_and_the_partial_guess_rows():
    data = PatternData([np.zeros((0, 3), np.int64)], [np.zeros((0, 3), np.int64)], [0])
    present = np.array([True, True, False])
    small = _small_supports(present, 64)
    weights = np.array(
        [
            [0.5, 1.0, 1.0],  # guess row on type 0: a start for task 0
            [0.5, 0.5, 1.0],  # on every present type: a start too, with its tasks
            [1.0, 1.0, 0.5],  # on an absent type only: nothing
            [1.0, 0.5, 1.0],  # required by no task: nothing
        ]
    )
    guess_requirement = np.array([[True], [True], [True], [False]])
    starts = _starts(data, small, present, weights, guess_requirement)
    assert len(starts) == len(small) + 3
    assert all(tasks is None for _, tasks in starts[: len(small) + 1])
    assert starts[len(small)][0].tolist() == [True, True, False]
    assert starts[len(small)][0] is not present  # a copy
    guessed = [(support.tolist(), tasks.tolist()) for support, tasks in starts[len(small) + 1 :]]
    assert guessed == [([True, False, False], [True]), ([True, True, False], [True])]
    # every type present and a guess row on all of them: that start is the full one already
    full = _starts(data, small, np.ones(3, bool), np.full((1, 3), 0.5), np.array([[True]]))
    assert len(full) == len(small) + 1


def test_evaluate_scores_gain_per_unit_of_support_cost():
    data = reduce_samples(TEAMS, np.zeros(4, int), VALID, 1)
    uncut = [np.ones(len(data.negatives[0]), bool)]
    weights = np.ones((1, 2))
    score, gain, row = _evaluate(data, (np.array([True, False]), None), uncut, weights, 2, 0.02)
    assert gain == 2 and score == 2.0
    assert row is not None and row.tolist() == [1.0, 0.0]
    # a guessed type costs half: the same row scores twice as much
    half = np.array([[0.5, 1.0]])
    assert _evaluate(data, (np.array([True, False]), None), uncut, half, 2, 0.02)[:2] == (4.0, 2)
    # type 1 alone cuts nothing ([0, 3] totals 3 against 0 and 1 on the valid teams)
    assert _evaluate(data, (np.array([False, True]), None), uncut, weights, 2, 0.02) == (0.0, 0, None)
    # nothing left uncut: no gain
    none = [np.zeros(len(data.negatives[0]), bool)]
    assert _evaluate(data, (np.array([True, False]), None), none, weights, 2, 0.02) == (0.0, 0, None)


def test_evaluate_sparsifies_a_support_larger_than_the_enumerated_ones():
    data = reduce_samples(TEAMS, np.zeros(4, int), VALID, 1)
    uncut = [np.ones(len(data.negatives[0]), bool)]
    # both types, none enumerated: the MILP keeps type 0 only and the row is refitted on it
    score, gain, row = _evaluate(data, (np.array([True, True]), None), uncut, np.ones((1, 2)), 0, 0.02)
    assert gain == 2 and score == 2.0
    np.testing.assert_allclose(row, [1.0, 0.0], atol=1e-9)


def test_evaluate_starts_from_the_tasks_a_guess_row_names():
    data = reduce_samples(TEAMS, np.zeros(4, int), VALID, 1)
    uncut = [np.ones(len(data.negatives[0]), bool)]
    start = (np.array([True, True]), np.array([False]))  # the guess row names no task: no start
    assert _evaluate(data, start, uncut, np.ones((1, 2)), 2, 0.02) == (0.0, 0, None)


def test_lazy_greedy_covers_the_negatives_with_the_best_scoring_rows():
    # task 0 needs two capabilities: 2 of type 0 and 2 of type 1. Invalid [1, 2] is cut by the
    # row on type 0, invalid [2, 1] by the row on type 1
    teams = np.array([[2, 2], [1, 2], [2, 1], [3, 3]])
    valid = np.array([True, False, False, True])
    data = reduce_samples(teams, np.zeros(4, int), valid, 1)
    present = np.array([True, True])
    small = _small_supports(present, 64)
    weights = np.ones((1, 2))
    starts = _starts(data, small, present, weights, np.array([[True]]))
    rows, left, log = _lazy_greedy(data, starts, weights, 2, 0.02, limit=10)
    supports = sorted(np.flatnonzero(r > 0).tolist() for r in rows)
    assert supports == [[0], [1]]
    assert [u.tolist() for u in left] == [[False, False]]
    assert [entry["gain"] for entry in log] == [1, 1]
    assert [entry["score"] for entry in log] == [1.0, 1.0]
    assert sorted(entry["support"] for entry in log) == [[0], [1]]
    # a limit of one row stops the cover with one negative left
    rows, left, log = _lazy_greedy(data, starts, weights, 2, 0.02, limit=1)
    assert len(rows) == 1 and int(left[0].sum()) == 1 and len(log) == 1


def test_infer_patterns_known_answer_with_its_log():
    result = infer_patterns(TEAMS, np.zeros(4, int), VALID, np.ones((2, 2), bool), np.ones((2, 1), bool))
    assert result.capability_mask.tolist() == [[True, False]]
    assert result.requirement_mask.tolist() == [[True]]
    np.testing.assert_allclose(result.rows, [[1.0, 0.0]], atol=1e-9)
    assert result.hopeless == [0] and result.no_positive == [] and result.uncut == 0
    assert result.log == [{"task": 0, "gain": 2, "score": 4.0, "support": [0]}]


def test_infer_patterns_searches_each_task_and_merges_what_one_row_can_do():
    # two tasks needing the same capability (type 0) at different thresholds: one row for both
    teams = np.array([[2, 0], [1, 0], [0, 3], [3, 0], [2, 3], [0, 3]])
    tasks = np.array([0, 0, 0, 1, 1, 1])
    valid = np.array([True, False, False, True, False, False])
    result = infer_patterns(teams, tasks, valid, np.ones((2, 2), bool), np.ones((2, 2), bool))
    assert result.capability_mask.tolist() == [[True, False]]
    assert result.requirement_mask.tolist() == [[True, True]]
    assert [entry["task"] for entry in result.log] == [0, 1]


def test_infer_patterns_refuses_all_valid_and_non_monotone_labels():
    masks = (np.ones((1, 2), bool), np.ones((1, 1), bool))
    with pytest.raises(PatternNotLearnableError, match="every labelled team is valid"):
        infer_patterns(TEAMS[VALID], np.zeros(2, int), VALID[VALID], *masks)
    teams = np.array([[1, 0], [2, 0], [0, 1], [0, 3]])
    valid = np.array([True, False, False, True])
    with pytest.raises(PatternNotLearnableError, match=r"of the same task \(task 0: 1\)"):
        infer_patterns(teams, np.zeros(4, int), valid, *masks)
    reported = infer_patterns(teams, np.zeros(4, int), valid, *masks, raise_errors=False)
    assert reported.hopeless == [1]


def test_infer_patterns_gives_a_task_without_valid_teams_a_full_row():
    teams = np.array([[1, 0], [0, 1], [1, 1], [2, 0]])
    tasks = np.array([0, 0, 1, 0])
    valid = np.array([True, False, False, True])
    result = infer_patterns(teams, tasks, valid, np.ones((1, 2), bool), np.ones((1, 2), bool))
    assert result.no_positive == [1]
    np.testing.assert_allclose(result.rows[-1], [0.5, 0.5])
    assert result.requirement_mask[-1].tolist() == [False, True]
    assert result.requirement_mask[:-1, 1].tolist() == [False] * (len(result.rows) - 1)


def test_infer_patterns_max_rows_and_uncut_count():
    teams = np.array([[2, 2], [1, 2], [2, 1], [3, 3]])
    valid = np.array([True, False, False, True])
    masks = (np.ones((2, 2), bool), np.ones((2, 1), bool))
    full = infer_patterns(teams, np.zeros(4, int), valid, *masks)
    assert len(full.rows) == 2 and full.uncut == 0
    one = infer_patterns(teams, np.zeros(4, int), valid, *masks, max_rows=1)
    assert len(one.rows) == 1 and one.uncut == 1
    # with no support enumerated only the full support is tried: (1/2, 1/2) cuts both negatives
    # (totals 3/2 against 2), so one row on both types does
    sparse = infer_patterns(teams, np.zeros(4, int), valid, *masks, max_enumerated=0)
    assert sparse.capability_mask.tolist() == [[True, True]] and sparse.uncut == 0


def test_infer_patterns_skips_tasks_without_invalid_teams():
    teams = np.array([[2, 0], [1, 0], [1, 1]])
    tasks = np.array([0, 0, 1])
    valid = np.array([True, False, True])
    result = infer_patterns(teams, tasks, valid, np.ones((1, 2), bool), np.ones((1, 2), bool))
    assert [entry["task"] for entry in result.log] == [0]
    assert result.requirement_mask[:, 1].tolist() == [False] * len(result.rows)


class _Refit:
    """A fitted learner's surface as choose_fit reads it."""

    def __init__(self, accepted: np.ndarray) -> None:
        self.capabilities_ = np.array([[0.5, 0.5]])
        self.requirements_ = np.array([[1.0]])
        self.objective_ = [0.25]
        self.status_ = [SolverStatus.OPTIMAL]
        self.accepted = accepted

    def predict(self, teams: np.ndarray, tasks: np.ndarray) -> np.ndarray:
        return self.accepted[: len(teams)]


def test_choose_fit_keeps_the_refit_unless_the_search_rejects_more_invalid_teams():
    search = infer_patterns(TEAMS, np.zeros(4, int), VALID, np.ones((1, 2), bool), np.ones((1, 1), bool))
    tasks = np.zeros(4, int)
    # the refit accepts no invalid team: kept (a tie with the search goes to the refit)
    kept = choose_fit(search, _Refit(np.array([False, False])), TEAMS, tasks, VALID, 1e-9)
    assert kept.info["model"] == "refit" and kept.info["negatives_accepted"] == {"refit": 0, "search": 0}
    assert kept.capabilities.tolist() == [[0.5, 0.5]] and kept.requirements.tolist() == [[1.0]]
    assert kept.objective.tolist() == [0.25] and kept.status == [SolverStatus.OPTIMAL]
    assert kept.info["n_capabilities"] == 1 and kept.info["uncut"] == 0
    assert kept.info["capability_mask"] == [[True, False]] and kept.info["requirement_mask"] == [[True]]
    assert kept.info["hopeless"] == [0] and kept.info["no_positive"] == [] and kept.info["log"] == search.log
    # the refit accepts one: the search's rows, thresholds mid-gap (valid 2, invalid [1, 0] at 1)
    own = choose_fit(search, _Refit(np.array([True, False])), TEAMS, tasks, VALID, 1e-9)
    assert own.info["model"] == "search" and own.info["negatives_accepted"] == {"refit": 1, "search": 0}
    np.testing.assert_allclose(own.capabilities, [[1.0, 0.0]], atol=1e-9)
    np.testing.assert_allclose(own.requirements, [[1.5]], atol=1e-9)
    assert own.capabilities is not search.rows
    assert np.isnan(own.objective).all() and own.objective.shape == (1,)
    assert own.status == [SolverStatus.FEASIBLE]


def test_choose_fit_gives_a_task_without_valid_teams_an_infinite_threshold():
    teams = np.array([[1, 0], [0, 1], [1, 1], [2, 0]])
    tasks = np.array([0, 0, 1, 0])
    valid = np.array([True, False, False, True])
    search = infer_patterns(teams, tasks, valid, np.ones((1, 2), bool), np.ones((1, 2), bool))
    chosen = choose_fit(search, _Refit(np.array([True, True])), teams, tasks, valid, 1e-9)
    assert chosen.info["model"] == "search" and chosen.info["no_positive"] == [1]
    b = chosen.requirements
    assert b[-1].tolist() == [0.0, np.inf]
    assert (b[:-1, 1] == 0).all()
