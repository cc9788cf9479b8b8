"""Known answers for the pattern search's building blocks (capreq.learn._pattern), one rule each.

Each instance is small enough to solve by hand: two or three agent types, a few teams, thresholds
and margins that are exact binary fractions, so a changed comparison, sign or bound shows.
"""

from __future__ import annotations

import numpy as np
import pytest

from capreq.learn._pattern import (
    GROW_ROUNDS,
    SEARCH_MARGIN,
    PatternData,
    cuts,
    grow,
    merge,
    place_thresholds,
    reduce_samples,
    row_lp,
    shortfall,
    sparsify,
)


def _data(positives: list[list[list[int]]], negatives: list[list[list[int]]], n_types: int) -> PatternData:
    """A PatternData from nested lists (an empty list is a (0, n_types) block)."""

    def block(points: list[list[int]]) -> np.ndarray:
        return np.array(points, dtype=np.int64).reshape(-1, n_types)

    return PatternData([block(p) for p in positives], [block(n) for n in negatives], [0] * len(positives))


def test_constants_are_the_documented_ones():
    assert SEARCH_MARGIN == 0.02
    assert GROW_ROUNDS == 6


def test_reduce_keeps_minimal_valid_maximal_invalid_and_counts_hopeless_per_task():
    teams = np.array(
        [
            [2, 0],  # task 0 valid
            [3, 1],  # task 0 valid, above [2, 0]: not minimal
            [1, 0],  # task 0 invalid, below [1, 2]: not maximal
            [1, 2],  # task 0 invalid
            [3, 0],  # task 0 invalid, dominates the valid [2, 0]: hopeless
            [0, 1],  # task 1 invalid only
        ]
    )
    tasks = np.array([0, 0, 0, 0, 0, 1])
    valid = np.array([True, True, False, False, False, False])
    data = reduce_samples(teams, tasks, valid, 3)
    assert data.n_tasks == 3
    assert data.positives[0].tolist() == [[2, 0]]
    assert sorted(data.negatives[0].tolist()) == [[1, 2]]
    assert data.hopeless == [1, 0, 0]
    assert data.positives[1].shape == (0, 2) and data.positives[1].dtype == np.int64
    assert data.negatives[1].tolist() == [[0, 1]]
    # task 2 has no labelled team at all: both blocks empty, with the agent types as columns
    assert data.positives[2].shape == (0, 2) and data.negatives[2].shape == (0, 2)
    assert data.negatives[2].dtype == np.int64


def test_row_lp_finds_the_only_row_that_keeps_the_valid_and_cuts_the_invalid():
    # valid [2, 0]; invalid [0, 3] and [1, 0]: only a = (1, 0) cuts [0, 3] (a1 must be 0)
    data = _data([[[2, 0]]], [[[0, 3], [1, 0]]], 2)
    a = row_lp(data, np.array([True, True]), [np.array([0, 1])], 0.25)
    np.testing.assert_allclose(a, [1.0, 0.0], atol=1e-9)
    hard = row_lp(data, np.array([True, True]), [np.array([0, 1])], 0.25, hard=True)
    np.testing.assert_allclose(hard, [1.0, 0.0], atol=1e-9)


def test_row_lp_hard_is_infeasible_when_an_active_negative_cannot_be_cut():
    # valid [1, 1]; invalid [2, 2] dominates it: no row cuts it
    data = _data([[[1, 1]]], [[[2, 2]]], 2)
    assert row_lp(data, np.array([True, True]), [np.array([0])], 0.25, hard=True) is None
    # soft: it still returns a row on the simplex (the shortfall is paid, not refused)
    soft = row_lp(data, np.array([True, True]), [np.array([0])], 0.25)
    assert soft is not None
    assert soft.sum() == pytest.approx(1.0)
    assert (soft >= 0).all()


def test_row_lp_margin_decides_feasibility_of_a_hard_cut():
    # valid [2, 0]; invalid [1, 0] lies 1 below with a = (1, 0): a margin of 1 is met, 1.5 not
    data = _data([[[2, 0]]], [[[1, 0]]], 2)
    support = np.array([True, False])
    np.testing.assert_allclose(row_lp(data, support, [np.array([0])], 1.0, hard=True), [1.0, 0.0])
    assert row_lp(data, support, [np.array([0])], 1.5, hard=True) is None


def test_row_lp_stays_on_its_support_and_returns_none_without_work():
    data = _data([[[2, 1, 0]]], [[[0, 0, 5]]], 3)
    a = row_lp(data, np.array([False, True, False]), [np.array([0])], 0.25)
    np.testing.assert_allclose(a, [0.0, 1.0, 0.0], atol=1e-9)
    assert a.shape == (3,)
    assert row_lp(data, np.array([False, False, False]), [np.array([0])], 0.25) is None
    assert row_lp(data, np.array([True, True, True]), [np.array([], dtype=np.int64)], 0.25) is None
    no_pos = _data([[]], [[[0, 0, 5]]], 3)
    assert row_lp(no_pos, np.array([True, True, True]), [np.array([0])], 0.25) is None


def test_row_lp_soft_minimises_total_shortfall_over_two_tasks():
    # task 0: valid [2, 0], invalid [0, 2]; task 1: valid [0, 2], invalid [2, 0]; one row
    # cannot cut both (it would need a0 > a1 and a1 > a0). The shortfalls are
    # 2 (a1 - a0) + 1/4 and 2 (a0 - a1) + 1/4, clipped at 0: their sum is 1/2 while
    # |a0 - a1| <= 1/8 and grows beyond, so the optimum keeps the row that close to the middle
    data = _data([[[2, 0]], [[0, 2]]], [[[0, 2]], [[2, 0]]], 2)
    a = row_lp(data, np.array([True, True]), [np.array([0]), np.array([0])], 0.25)
    assert a is not None
    assert a.sum() == pytest.approx(1.0)
    assert abs(a[0] - a[1]) <= 0.125 + 1e-9
    assert row_lp(data, np.array([True, True]), [np.array([0]), np.array([0])], 0.25, hard=True) is None


def test_row_lp_prefers_high_thresholds_among_equal_shortfall():
    # valid [2, 2]; invalid [1, 0] and [0, 1]: every a on the simplex cuts both by >= 1, the tiny
    # reward on b then breaks the tie for nothing but the row stays on the simplex
    data = _data([[[2, 2]]], [[[1, 0], [0, 1]]], 2)
    a = row_lp(data, np.array([True, True]), [np.array([0, 1])], 0.5, hard=True)
    assert a is not None and a.sum() == pytest.approx(1.0)
    assert ((data.negatives[0] @ a) <= (data.positives[0] @ a).min() - 0.5 + 1e-9).all()


def test_cuts_is_inclusive_at_exactly_the_margin_and_empty_when_a_side_is_missing():
    data = _data([[[2, 0]], [], [[1, 1]]], [[[1, 0], [0, 5], [3, 0]], [[1, 1]], []], 2)
    out = cuts(data, np.array([1.0, 0.0]), 1.0)
    assert out[0].tolist() == [True, True, False]  # 1 <= 2 - 1 (on the margin), 0 <= 1, 3 > 1
    assert out[1].tolist() == [False] and out[1].dtype == bool  # no valid team: nothing counts as cut
    assert out[2].tolist() == [] and out[2].dtype == bool
    # the threshold is the lowest valid total
    two = _data([[[2, 0], [4, 0]]], [[[1, 0], [3, 0]]], 2)
    assert cuts(two, np.array([1.0, 0.0]), 1.0)[0].tolist() == [True, False]


def test_shortfall_is_the_distance_above_the_lowest_valid_total():
    data = _data([[[2, 0], [4, 1]], [], [[1, 0]]], [[[1, 0], [3, 3]], [[1, 1]], []], 2)
    out = shortfall(data, np.array([0.5, 0.5]))
    np.testing.assert_allclose(out[0], [0.5 - 1.0, 3.0 - 1.0])
    assert out[1].tolist() == [np.inf]
    assert out[2].tolist() == []


def test_grow_on_one_type_uses_that_type_and_half_the_margin():
    # a = (1, 0): valid total 2; invalid totals 1.5 (cut by 0.5 = margin / 2) and 2 (not cut)
    data = _data([[[2, 0]]], [[[1, 7], [2, 0]]], 2)
    uncut = [np.array([True, True])]
    a, cut = grow(data, np.array([True, False]), uncut, uncut, 1.0) or (None, None)
    assert a is not None
    assert a.tolist() == [1.0, 0.0] and a.dtype == float
    assert cut[0].tolist() == [True, False]
    # nothing it would cut is still uncut: no row
    assert grow(data, np.array([True, False]), uncut, [np.array([False, True])], 1.0) is None
    # [1, 0] sits 1 below: cut by margin / 2 = 0.75 but not by the margin 1.5
    half = _data([[[2, 0]]], [[[1, 0]]], 2)
    found = grow(half, np.array([True, False]), [np.array([True])], [np.array([True])], 1.5)
    assert found is not None and found[1][0].tolist() == [True]


def test_grow_solves_the_lp_and_reports_what_it_cuts():
    data = _data([[[2, 0]]], [[[0, 3], [1, 0]]], 2)
    uncut = [np.array([True, True])]
    found = grow(data, np.array([True, True]), uncut, uncut, 0.25)
    assert found is not None
    a, cut = found
    np.testing.assert_allclose(a, [1.0, 0.0], atol=1e-9)
    assert cut[0].tolist() == [True, True]
    # an empty start solves nothing
    assert grow(data, np.array([True, True]), [np.array([False, False])], uncut, 0.25) is None


def test_grow_refocuses_on_the_negatives_it_nearly_cuts():
    # valid [4, 0] and [0, 4]; invalid [3, 0], [0, 3] and [3, 3]. [3, 3] cannot be cut (on the
    # simplex it totals 3, the lowest valid total is at most 4 - its share); starting from all
    # three, the row must give up [3, 3] and then can cut both others: a = (1/2, 1/2) totals 2
    # on the valid teams, 1.5 on [3, 0] and [0, 3]
    data = _data([[[4, 0], [0, 4]]], [[[3, 0], [0, 3], [3, 3]]], 2)
    uncut = [np.array([True, True, True])]
    found = grow(data, np.array([True, True]), uncut, uncut, 0.25)
    assert found is not None
    a, cut = found
    np.testing.assert_allclose(a, [0.5, 0.5], atol=1e-6)
    assert cut[0].tolist() == [True, True, False]


def test_grow_keeps_the_best_round_not_the_last():
    # only the negatives still uncut count as gain
    data = _data([[[2, 0]]], [[[0, 3], [1, 0]]], 2)
    start = [np.array([True, True])]
    found = grow(data, np.array([True, True]), start, [np.array([False, True])], 0.25)
    assert found is not None
    assert found[1][0].tolist() == [True, True]


def test_sparsify_keeps_the_fewest_weighted_types_that_still_cut():
    # valid [2, 2, 0]; invalid [1, 0, 3]: type 1 alone cuts it (2 vs 0), type 0 alone too (2 vs 1)
    data = _data([[[2, 2, 0]]], [[[1, 0, 3]]], 3)
    cut = [np.array([True])]
    a = np.array([0.4, 0.4, 0.2])
    chosen = sparsify(data, a, cut, np.array([1.0, 1.0, 1.0]), 0.25)
    assert chosen.dtype == bool and chosen.sum() == 1 and not chosen[2]
    # make type 1 cheap: it is the one kept
    assert sparsify(data, a, cut, np.array([1.0, 0.5, 1.0]), 0.25).tolist() == [False, True, False]
    assert sparsify(data, a, cut, np.array([0.5, 1.0, 1.0]), 0.25).tolist() == [True, False, False]


def test_sparsify_needs_two_types_when_neither_alone_cuts():
    # valid [2, 2]; invalid [3, 0] and [0, 3]: a type alone cannot cut the other's negative
    data = _data([[[2, 2]]], [[[3, 0], [0, 3]]], 2)
    chosen = sparsify(data, np.array([0.5, 0.5]), [np.array([True, True])], np.ones(2), 0.25)
    assert chosen.tolist() == [True, True]


def test_sparsify_respects_the_margin():
    # valid [2, 0, 1]; invalid [1, 0, 0]: type 0 alone cuts it by 1, type 2 alone by 1 too,
    # type 2 is cheaper; a margin of 1.5 only the pair (0, 2)... none cuts by 1.5 except type 0
    data = _data([[[2, 0, 1]]], [[[1, 0, 0]]], 3)
    cut = [np.array([True])]
    weights = np.array([1.0, 1.0, 0.5])
    assert sparsify(data, np.array([0.5, 0.0, 0.5]), cut, weights, 1.0).tolist() == [False, False, True]
    assert sparsify(data, np.array([1.0, 0.0, 0.0]), cut, weights, 1.5).tolist() == [True, False, False]


def test_sparsify_gives_each_cut_task_its_own_threshold():
    # two tasks cut by type 0 alone, at thresholds 2 and 3: one type is enough for both
    data = _data([[[2, 0]], [[3, 0]]], [[[1, 0]], [[1, 0]]], 2)
    cut = [np.array([True]), np.array([True])]
    assert sparsify(data, np.array([0.5, 0.5]), cut, np.ones(2), 0.25).tolist() == [True, False]


def test_sparsify_thresholds_are_continuous():
    # valid [1, 2] and [2, 1], invalid [2, 0] and [0, 2]: both types are needed and the threshold
    # lies in [1 + margin, 1 + min(a)], which holds no integer; `a` is only the fallback
    data = _data([[[1, 2], [2, 1]]], [[[2, 0], [0, 2]]], 2)
    chosen = sparsify(data, np.array([1.0, 0.0]), [np.array([True, True])], np.ones(2), 0.25)
    assert chosen.tolist() == [True, True]


def test_sparsify_falls_back_to_the_row_support_when_infeasible():
    data = _data([[[1, 1]]], [[[2, 2]]], 2)
    a = np.array([0.7, 0.0])
    assert sparsify(data, a, [np.array([True])], np.ones(2), 0.25).tolist() == [True, False]


def test_sparsify_ignores_the_tasks_not_cut():
    # task 1's negative would need type 1, but it is not in `cut`
    data = _data([[[2, 0]], [[0, 2]]], [[[1, 0]], [[2, 0]]], 2)
    cut = [np.array([True]), np.array([False])]
    assert sparsify(data, np.array([0.5, 0.5]), cut, np.ones(2), 0.25).tolist() == [True, False]


def test_merge_folds_a_row_into_a_larger_one_that_can_do_both_jobs():
    # task 0: valid [2, 0], invalid [0, 0]... use [1, 0]; task 1: valid [2, 1], invalid [1, 0]
    data = _data([[[2, 0]], [[2, 1]]], [[[1, 0]], [[1, 0]]], 2)
    rows = np.array([[1.0, 0.0], [0.5, 0.5]])
    requirement = np.array([[True, False], [False, True]])
    merged_rows, merged_req = merge(data, rows, requirement, 0.25)
    assert len(merged_rows) == 1
    assert merged_req.tolist() == [[True, True]]
    # the inputs are left alone
    assert rows.tolist() == [[1.0, 0.0], [0.5, 0.5]]
    assert requirement.tolist() == [[True, False], [False, True]]
    # the merged row still cuts both tasks' negatives by the margin
    for task, cut in enumerate(cuts(data, merged_rows[0], 0.25)):
        assert cut.all(), task


def test_merge_keeps_rows_whose_jobs_conflict_or_whose_supports_do_not_nest():
    # task 0 needs type 0 (invalid [0, 3]), task 1 needs type 1 (invalid [3, 0])
    data = _data([[[2, 0]], [[0, 2]]], [[[0, 3]], [[3, 0]]], 2)
    rows = np.array([[1.0, 0.0], [0.0, 1.0]])
    requirement = np.array([[True, False], [False, True]])
    kept_rows, kept_req = merge(data, rows, requirement, 0.25)
    assert kept_rows.tolist() == rows.tolist() and kept_req.tolist() == requirement.tolist()
    # the full row cuts nothing of task 1 ([3, 0] totals 1.5 > 1): it only has to keep task 1's
    # valid team, so it takes over task 0's cut and both rows become one
    full = np.array([[1.0, 0.0], [0.5, 0.5]])
    kept_rows, kept_req = merge(data, full, requirement, 0.25)
    assert kept_req.tolist() == [[True, True]]
    assert cuts(data, kept_rows[0], 0.25)[0].tolist() == [True]


def test_merge_goes_small_into_big_and_the_merged_row_may_shrink():
    # rows on {0}, {0, 1}, {1} for tasks 0, 1, 2. The row on {0} merges into the row on {0, 1}
    # first; the merged LP (task 0: a0 >= 1/4; task 1 always cut) rewards high thresholds
    # b0 = 2 a0, so it lands on a = (1, 0), and the row on {1} no longer nests in it
    data = _data([[[2, 0]], [[2, 2]], [[0, 2]]], [[[1, 0]], [[1, 1]], [[0, 1]]], 2)
    rows = np.array([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])
    requirement = np.eye(3, dtype=bool)
    merged_rows, merged_req = merge(data, rows, requirement, 0.25)
    assert merged_req.tolist() == [[True, True, False], [False, False, True]]
    np.testing.assert_allclose(merged_rows, [[1.0, 0.0], [0.0, 1.0]], atol=1e-9)


def test_place_thresholds_puts_b_mid_gap_below_the_lowest_valid_total():
    # one row a = (1, 0): valid totals 4 and 6 (tight 4); invalid totals 1 and 2, both cut only
    # by this row: b = (4 + 2) / 2 = 3
    data = _data([[[4, 0], [6, 1]]], [[[1, 5], [2, 0]]], 2)
    b = place_thresholds(data, np.array([[1.0, 0.0]]), np.array([[True]]), 0.5)
    assert b.tolist() == [[3.0]]


def test_place_thresholds_ignores_negatives_cut_by_two_rows_and_uses_tight_without_any():
    # rows (1, 0) and (0, 1) both required; invalid [1, 1] is cut by both (not counted), [0, 3] only
    # by row 0 (total 0, tight 2: b = 1), row 1 cuts nothing alone: b = its tight total 2
    data = _data([[[2, 2], [3, 5]]], [[[1, 1], [0, 3]]], 2)
    rows = np.array([[1.0, 0.0], [0.0, 1.0]])
    b = place_thresholds(data, rows, np.array([[True], [True]]), 0.5)
    assert b.tolist() == [[1.0], [2.0]]


def test_place_thresholds_margin_and_unrequired_rows():
    # invalid total 3.5 with tight 4: cut by margin 0.5 (b = 3.75), not by margin 1 (b = tight 4)
    data = _data([[[4, 0]], [[1, 1]], []], [[[3.5, 0]], [], [[1, 0]]], 2)
    data.negatives[0] = np.array([[3.5, 0.0]])
    req = np.array([[True, False, True]])
    rows = np.array([[1.0, 0.0]])
    assert place_thresholds(data, rows, req, 0.5).tolist() == [[3.75, 0.0, 0.0]]
    assert place_thresholds(data, rows, req, 1.0).tolist() == [[4.0, 0.0, 0.0]]
    # task 1 required but without negatives: its tight total; task 2 without positives: 0
    both = np.array([[True, True, True]])
    assert place_thresholds(data, rows, both, 0.5).tolist() == [[3.75, 1.0, 0.0]]
    # a task before the others that no row serves, or without valid teams, skips only itself
    first = _data([[], [[4, 0]]], [[[1, 0]], [[3.5, 0]]], 2)
    first.negatives[1] = np.array([[3.5, 0.0]])
    assert place_thresholds(first, rows, np.array([[True, True]]), 0.5).tolist() == [[0.0, 3.75]]
    assert place_thresholds(first, rows, np.array([[False, True]]), 0.5).tolist() == [[0.0, 3.75]]
    skipped = _data([[[1, 0]], [[4, 0]]], [[[0, 0]], [[3.5, 0]]], 2)
    skipped.negatives[1] = np.array([[3.5, 0.0]])
    assert place_thresholds(skipped, rows, np.array([[False, True]]), 0.5).tolist() == [[0.0, 3.75]]


def test_grow_counts_a_cut_at_half_the_margin_not_less():
    # one type: valid total 2, invalid total 1 lies 1 below; margin 2.5: 1 < 1.25, not cut
    data = _data([[[2, 0]]], [[[1, 0]]], 2)
    assert grow(data, np.array([True, False]), [np.array([True])], [np.array([True])], 2.5) is None
    # two types, the LP branch: [0, 4] is cut by a = (1, 0) with threshold 4; [3, 0] lies 1 below
    # it, within half the margin 2.5, so it is not counted as cut
    lp = _data([[[4, 0]]], [[[0, 4], [3, 0]]], 2)
    found = grow(lp, np.array([True, True]), [np.array([True, False])], [np.array([True, True])], 2.5)
    assert found is not None
    np.testing.assert_allclose(found[0], [1.0, 0.0], atol=1e-9)
    assert found[1][0].tolist() == [True, False]


def _best_total_shortfall(data: PatternData, margin: float) -> float:
    """The least total hinge max(0, a.z - min_pos a.y + margin) over a fine grid of a = (t, 1 - t)."""
    best = np.inf
    for t in np.linspace(0.0, 1.0, 2001):
        a = np.array([t, 1.0 - t])
        total = sum(
            np.maximum(0.0, neg @ a - (pos @ a).min() + margin).sum()
            for pos, neg in zip(data.positives, data.negatives, strict=True)
            if len(pos) and len(neg)
        )
        best = min(best, total)
    return float(best)


@pytest.mark.parametrize(
    "positives, negatives",
    [
        ([[[2, 0], [0, 2]]], [[[3, 0], [0, 3], [1, 1]]]),
        ([[[3, 1]], [[1, 3]]], [[[0, 3], [3, 0]], [[3, 0], [2, 2]]]),
        ([[[2, 2]]], [[[4, 0], [0, 1], [1, 3]]]),
    ],
)
def test_row_lp_soft_reaches_the_least_total_shortfall(positives, negatives):
    data = _data(positives, negatives, 2)
    active = [np.arange(len(n)) for n in data.negatives]
    a = row_lp(data, np.array([True, True]), active, 0.25)
    assert a is not None and a.sum() == pytest.approx(1.0)
    got = sum(
        np.maximum(0.0, neg @ a - (pos @ a).min() + 0.25).sum()
        for pos, neg in zip(data.positives, data.negatives, strict=True)
    )
    assert got == pytest.approx(_best_total_shortfall(data, 0.25), abs=2e-3)


def _three_rows() -> tuple[PatternData, np.ndarray, np.ndarray]:
    """Rows on {0} (task 0), {1, 2} (task 1) and {0, 1} (task 2); only {0} nests, in {0, 1}."""
    data = _data(
        [[[2, 0, 9]], [[0, 2, 2]], [[2, 2, 0]]],
        [[[1, 0, 0]], [[0, 1, 1]], [[1, 1, 0]]],
        3,
    )
    rows = np.array([[1.0, 0.0, 0.0], [0.0, 0.5, 0.5], [0.5, 0.5, 0.0]])
    return data, rows, np.eye(3, dtype=bool)


def test_merge_looks_past_a_larger_row_that_does_not_hold_the_support():
    data, rows, requirement = _three_rows()
    merged_rows, merged_req = merge(data, rows, requirement, 0.25)
    # {0} goes into {0, 1} (past {1, 2}); {1, 2} and {0, 1} do not nest: two rows
    assert merged_req.tolist() == [[False, True, False], [True, False, True]]
    np.testing.assert_allclose(merged_rows[0], [0.0, 0.5, 0.5])
    # the merged row stays on the larger row's support, though type 2 would raise task 0's threshold
    assert merged_rows[1][2] == 0.0 and merged_rows[1].sum() == pytest.approx(1.0)


def test_merge_must_keep_only_what_each_row_cut_for_its_tasks():
    # task 0 also has an invalid team [2, 1, 0] that its row (1, 0, 0) does not cut; a row on
    # {0, 1} could not cut it (it totals at least the valid [2, 0, 9]'s share on {0, 1}), yet
    # the merge only has to keep the cuts already made
    data, rows, requirement = _three_rows()
    data.negatives[0] = np.array([[1, 0, 0], [2, 1, 0]])
    _, merged_req = merge(data, rows, requirement, 0.25)
    assert len(merged_req) == 2


def test_merge_refuses_when_no_row_on_the_larger_support_does_both_jobs():
    # task 0 needs a0 - a1 >= 1/4, task 1 needs a1 - a0 >= 1/8: no row on {0, 1} does both
    data = _data([[[1, 0]], [[0, 2]]], [[[0, 1]], [[2, 0]]], 2)
    rows = np.array([[1.0, 0.0], [0.2, 0.8]])
    requirement = np.eye(2, dtype=bool)
    assert cuts(data, rows[1], 0.25)[1].tolist() == [True]
    kept_rows, kept_req = merge(data, rows, requirement, 0.25)
    assert kept_rows.tolist() == rows.tolist() and kept_req.tolist() == requirement.tolist()


def test_merge_takes_the_smallest_row_first_wherever_it_stands():
    data = _data([[[2, 2]], [[2, 0]]], [[[1, 1]], [[1, 0]]], 2)
    rows = np.array([[0.5, 0.5], [1.0, 0.0]])
    merged_rows, merged_req = merge(data, rows, np.eye(2, dtype=bool), 0.25)
    assert merged_req.tolist() == [[True, True]]
    assert len(merged_rows) == 1
