"""Centring a level model between its tightest valid and invalid training teams (known answers)."""

from __future__ import annotations

import numpy as np

from capreq.learn import CapabilityLearner
from capreq.learn._levels import centre_levels
from capreq.model import level_capability


def _predict(levels: np.ndarray, b: np.ndarray, teams: np.ndarray, tasks: np.ndarray) -> np.ndarray:
    return np.all(level_capability(levels, teams) >= b[:, tasks].T - 1e-7, axis=1)


def test_one_type_is_centred_between_the_counts_the_labels_show() -> None:
    """Task 0: 1 agent valid, 0 invalid; task 1: 4 valid, 3 invalid. Equal weights, b mid-gap."""
    teams = np.array([[1], [0], [4], [3]])
    tasks = np.array([0, 0, 1, 1])
    valid = np.array([True, False, True, False])
    levels, b = centre_levels(
        np.ones((1, 1, 4)), np.array([[1.0, 4.0]]), teams, tasks, valid, level_penalty=0.01
    )
    np.testing.assert_allclose(levels, np.ones((1, 1, 4)), atol=1e-9)  # a step would shrink the task-1 gap
    np.testing.assert_allclose(b, [[0.5, 3.5]], atol=1e-9)


def test_one_is_enough_moves_to_the_middle_of_its_room() -> None:
    """The relay/radio example of docs/learning.md: the fit leaves a margin of 0.001, centring 1/6.

    Task 0: relay + radio valid, four relays not; task 1: a relay valid, two radios not. The largest
    margin t: relay counted once with weight R, radio once with 1 - R; task 0 gives 1 - R >= 2t,
    task 1 gives R - (1 - R) >= 2t, so R = 2/3, t = 1/6, b = (5/6, 1/2).
    """
    teams = np.array([[1, 1], [4, 0], [1, 0], [0, 2]])
    tasks = np.array([0, 0, 1, 1])
    valid = np.array([True, False, True, False])
    masks = np.ones((1, 2), bool), np.ones((1, 2), bool)
    fit = CapabilityLearner(*masks, use_negatives=True, features="levels", centre=False)
    fit.fit(teams, tasks, valid)
    levels, b = centre_levels(fit.levels_, fit.requirements_, teams, tasks, valid, level_penalty=0.01)
    expected = np.zeros((1, 2, 4))
    expected[0, :, 0] = [2 / 3, 1 / 3]
    np.testing.assert_allclose(levels, expected, atol=1e-7)
    np.testing.assert_allclose(b, [[5 / 6, 1 / 2]], atol=1e-7)
    np.testing.assert_array_equal(_predict(levels, b, teams, tasks), valid)  # every label kept
    assert fit.levels_[0, 0, 0] > 0.9  # the fit as solved: the relay all but alone, a margin of 0.001
    default = CapabilityLearner(*masks, use_negatives=True, features="levels").fit(teams, tasks, valid)
    np.testing.assert_allclose(default.levels_, expected, atol=1e-7)  # the learner centres by default
    np.testing.assert_allclose(default.requirements_, [[5 / 6, 1 / 2]], atol=1e-7)
    np.testing.assert_allclose(default.capabilities_, expected[:, :, 0], atol=1e-7)


def test_what_the_fit_does_not_cut_stays_as_it_is() -> None:
    """A row that cuts no invalid team keeps its tight threshold; an uncut invalid team stays accepted."""
    teams = np.array([[2], [3], [5]])
    tasks = np.array([0, 0, 0])
    valid = np.array([True, False, True])  # 3 invalid dominates 2 valid: no model cuts it
    levels = np.ones((1, 1, 5))
    levels_out, b = centre_levels(levels, np.array([[2.0]]), teams, tasks, valid, level_penalty=0.01)
    np.testing.assert_array_equal(levels_out, levels)
    np.testing.assert_array_equal(b, [[2.0]])
