"""Synthetic ground truth: the paper's cases, determinism, patterns, valid shares, pattern flips."""

from __future__ import annotations

import numpy as np
import pytest

from capreq.errors import DataError
from capreq.experiment._synthetic import CASES, flip_pattern, make_ground_truth


def test_cases_match_the_papers_table() -> None:
    sizes = {c: (s.n_tasks, s.n_types, s.n_capabilities, s.n_s) for c, s in CASES.items()}
    assert sizes == {
        0: (8, 6, 8, 5),
        1: (8, 6, 8, 5),
        2: (8, 6, 16, 5),
        3: (8, 6, 32, 5),
        4: (20, 6, 8, 5),
        5: (40, 6, 8, 5),
        6: (40, 6, 16, 5),
        7: (40, 6, 32, 5),
    }
    for spec in CASES.values():  # mean space within 15 % of the paper's 1.5k / 6k / 7.5k
        assert abs(spec.mean_space() - spec.paper_mean_space) <= 0.15 * spec.paper_mean_space
        assert len(spec.type_counts()) == spec.n_tasks


def test_same_seed_same_ground_truth_and_data() -> None:
    first = make_ground_truth(1, np.random.default_rng(7))
    second = make_ground_truth(1, np.random.default_rng(7))
    other = make_ground_truth(1, np.random.default_rng(8))
    np.testing.assert_array_equal(first.A, second.A)
    np.testing.assert_array_equal(first.b, second.b)
    assert not np.array_equal(first.A, other.A)
    for got, want in zip(
        first.random_subset(50, np.random.default_rng(1)),
        second.random_subset(50, np.random.default_rng(1)),
        strict=True,
    ):
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("case", [0, 1, 3, 4])
def test_ground_truth_structure_and_valid_share(case: int) -> None:
    spec = CASES[case]
    truth = make_ground_truth(case, np.random.default_rng(case))
    assert truth.A.shape == (spec.n_capabilities, spec.n_types)
    assert truth.b.shape == (spec.n_capabilities, spec.n_tasks)
    np.testing.assert_allclose(truth.A.sum(axis=1), 1.0)
    holders = truth.capability_mask.sum(axis=1)
    assert holders.min() >= 1 and holders.max() <= 4  # 2-3 drawn, +1 when a type needed a holder
    assert truth.capability_mask.any(axis=0).all()  # every agent type holds a capability
    required = truth.requirement_mask.sum(axis=0)
    assert required.min() >= 1 and required.max() <= 3
    assert np.all(truth.b[truth.requirement_mask] > 0)
    share = truth.valid_share()
    assert share.min() >= 0.2 and share.max() <= 0.75
    sizes = sorted(set(truth.space_sizes().tolist()))
    assert set(sizes) <= {1295, 7775}
    teams, tasks, valid = truth.dataset()
    assert len(teams) == truth.space_sizes().sum()
    np.testing.assert_array_equal(valid, truth.labels(teams, tasks))


def test_random_subset_is_capped_and_drawn_from_each_space() -> None:
    truth = make_ground_truth(0, np.random.default_rng(3))
    teams, tasks, _ = truth.random_subset(200, np.random.default_rng(0))
    assert np.bincount(tasks).tolist() == [200] * 8
    for task, space in enumerate(truth.spaces):
        rows = teams[tasks == task]
        assert space.contains(rows).all()
        assert len(np.unique(rows, axis=0)) == len(rows)  # without replacement


def test_flip_pattern_flips_the_share_and_keeps_rows() -> None:
    mask = np.zeros((10, 6), dtype=bool)
    mask[np.arange(10), np.arange(10) % 6] = True  # one entry per row
    flipped = flip_pattern(mask, 0.1, np.random.default_rng(0), keep_rows_nonempty=True)
    assert int(np.sum(flipped != mask)) == 6
    assert flipped.any(axis=1).all()
    free = flip_pattern(mask, 0.5, np.random.default_rng(0))
    assert int(np.sum(free != mask)) == 30
    with pytest.raises(DataError):
        flip_pattern(mask, 1.5, np.random.default_rng(0))


def test_unknown_case_is_named() -> None:
    with pytest.raises(DataError, match="unknown case 9"):
        make_ground_truth(9, np.random.default_rng(0))
