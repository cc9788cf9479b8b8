"""What the labels can identify of a pattern, and what "auto" takes as evidence against a row."""

from __future__ import annotations

import itertools

import numpy as np

from capreq.experiment._pattern_eval import _matched_f1
from capreq.learn import CapabilityLearner, predict_sparse
from capreq.learn._pattern import SEARCH_MARGIN, reduce_samples
from capreq.learn._pattern_prune import consolidate, exact_reduction
from capreq.learn._pattern_search import infer_patterns
from capreq.learn._pattern_select import Selection, pick_k

# Two types, one task, 0-3 agents each. Capability 0 is held by both types, but type 1's share is too
# small to matter on this space (0.9 y0 + 0.1 y1 >= 1.8 iff y0 >= 2 here); capability 1 (y0 + y1 >= 1)
# is implied by capability 0. Every team is labelled as by "y0 >= 2" alone: one row, one type.
TRUE_A = np.array([[0.9, 0.1], [0.5, 0.5]])
TRUE_B = np.array([[1.8], [0.5]])


def _space() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    teams = np.array(list(itertools.product(range(4), repeat=2)))
    tasks = np.zeros(len(teams), dtype=np.int64)
    return teams, tasks, predict_sparse(TRUE_A, TRUE_B, teams, tasks)


def _pattern(capabilities: np.ndarray, requirements: np.ndarray) -> np.ndarray:
    return np.hstack([capabilities > 0, requirements > 0])


def test_every_team_labelled_and_still_only_the_distinguishable_pattern_is_claimed() -> None:
    teams, tasks, valid = _space()
    assert np.array_equal(valid, teams[:, 0] >= 2)  # the premise: the two patterns label alike
    learner = CapabilityLearner(
        np.ones((2, 2), bool), np.ones((2, 1), bool), infer_pattern=True, use_negatives=True
    ).fit(teams, tasks, valid)
    assert _pattern(learner.capabilities_, learner.requirements_).tolist() == [[True, False, True]]
    assert np.array_equal(learner.predict(teams, tasks), valid)
    rows, required = exact_reduction(teams, tasks, valid, TRUE_A, TRUE_B > 0)
    exact = _pattern(rows, required)
    assert exact.tolist() == [[True, False, True]]
    # so against the truth no method that reports the smallest fitting pattern scores above 0.5
    truth = _pattern(TRUE_A, TRUE_B)
    assert _matched_f1(truth, exact) == 0.5
    assert _matched_f1(exact, _pattern(learner.capabilities_, learner.requirements_)) == 1.0


def test_no_entry_of_a_learned_pattern_can_be_dropped_with_every_cut_kept() -> None:
    """The search's pattern is a fixed point of the consolidation: each entry is needed by a label.

    On these 240 teams the rows found task by task hold one entry no label needs (16 entries before
    the consolidation, 15 after), so the check fails if the search stops consolidating.
    """
    rng = np.random.default_rng(2)
    a = np.array([[0.5, 0.5, 0.0, 0.0], [0.0, 0.0, 0.4, 0.6], [0.3, 0.0, 0.0, 0.7]])
    b = np.array([[1.4, 0.0, 1.1], [1.5, 1.3, 0.0], [0.0, 1.2, 1.6]])
    teams = rng.integers(0, 4, size=(240, 4))
    tasks = rng.integers(0, 3, size=240)
    valid = predict_sparse(a, b, teams, tasks)
    result = infer_patterns(teams, tasks, valid, np.ones((4, 4), bool), np.ones((4, 3), bool))
    data = reduce_samples(teams, tasks, valid, 3)
    rows, required = consolidate(data, result.rows, result.requirement_mask, SEARCH_MARGIN / 4)
    assert (rows > 0).sum() + required.sum() == result.capability_mask.sum() + result.requirement_mask.sum()


def test_auto_drops_a_row_only_when_the_held_out_teams_say_it_hurts() -> None:
    """The assumption of "auto": a flat end of the held-out curve is no evidence against a row."""
    assert pick_k({1: 0.30, 2: 0.005, 3: 0.005}, 0.002) == 3  # a tie keeps the row
    assert pick_k({1: 0.30, 2: 0.005, 3: 0.006}, 0.002) == 3  # within the tolerance
    assert pick_k({1: 0.30, 2: 0.005, 3: 0.020}, 0.002) == 2  # the third row rejects held-out teams
    assert Selection(2, {1: 0.3, 2: 0.0, 3: 0.1}, 10).dropped == 1
