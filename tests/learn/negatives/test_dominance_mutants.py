"""The dominance helpers' edges: unique_rows' coercion and refusal, and grids too big to allocate
(the cell count multiplies over every axis, so such a grid takes the pairwise path)."""

from __future__ import annotations

import numpy as np
import pytest

from capreq.learn.negatives import _dominance


def test_unique_rows_reads_integral_floats_as_int64_and_refuses_other_shapes() -> None:
    got = _dominance.unique_rows(np.array([[2.0, 1.0], [0.0, 3.0], [2.0, 1.0]]))
    assert got.dtype == np.int64 and got.tolist() == [[0, 3], [2, 1]]
    with pytest.raises(ValueError, match=r"^points must be 2-D, got shape \(3,\)$"):
        _dominance.unique_rows(np.zeros(3))


def test_twenty_axes_of_ten_values_are_compared_pairwise() -> None:
    """10**20 cells: no grid; the frontier and the dominance test still come out right."""
    low = np.zeros(20, dtype=np.int64)
    high = np.full(20, 9, dtype=np.int64)
    mixed = np.array([9] * 10 + [0] * 10)
    points = np.vstack([high, mixed, low, mixed])
    assert _dominance.minimal_points(points).tolist() == [low.tolist()]
    assert _dominance.maximal_points(points).tolist() == [high.tolist()]
    refs = np.vstack([mixed, mixed[::-1]])
    assert _dominance.dominates_any(np.vstack([high, low, mixed]), refs).tolist() == [True, False, True]


def test_results_are_int64_and_bool_whatever_the_input_dtype() -> None:
    """Integral floats are read as counts; the edge cases answer bool arrays, not 0.0 or 1.0."""
    points = np.array([[2.0, 0.0], [1.0, 1.0], [2.0, 1.0]])
    minimal = _dominance.minimal_points(points)
    assert minimal.dtype == np.int64 and minimal.tolist() == [[1, 1], [2, 0]]
    got = _dominance.dominates_any(points, np.array([[1.0, 1.0]]))
    assert got.dtype == bool and got.tolist() == [False, True, True]
    for edge in (
        _dominance.dominates_any(np.array([[1, 1]]), np.zeros((0, 2), int)),
        _dominance.dominates_any(np.zeros((0, 2), int), np.array([[1, 1]])),
        _dominance.dominates_any(np.zeros((2, 0), int), np.zeros((1, 0), int)),
    ):
        assert edge.dtype == bool


def test_the_pairwise_path_judges_every_point_past_two_chunks() -> None:
    """2100 points on a 10**20-cell box: compared in chunks of 1024, the last ones too."""
    high = np.full(20, 9, dtype=np.int64)
    low = np.zeros(20, dtype=np.int64)
    points = np.vstack([np.tile(high, (2099, 1)), low])
    got = _dominance.dominates_any(points, np.vstack([np.array([9] * 10 + [0] * 10), high]))
    assert got.tolist() == [True] * 2099 + [False]
