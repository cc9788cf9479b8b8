"""The dominance reductions agree with brute force, on the grid path and the pairwise fallback."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from capreq.learn.negatives import _dominance as reduce


def brute_minimal(points: np.ndarray) -> set[tuple[int, ...]]:
    """Distinct rows with no other row <= them."""
    uniq = {tuple(p) for p in points}
    return {
        p for p in uniq if not any(q != p and all(a <= b for a, b in zip(q, p, strict=True)) for q in uniq)
    }


def brute_dominates(points: np.ndarray, refs: np.ndarray) -> list[bool]:
    """Each point >= some ref componentwise."""
    return [any(np.all(r <= p) for r in refs) for p in points]


point_sets = st.integers(1, 4).flatmap(
    lambda d: st.lists(st.lists(st.integers(0, 5), min_size=d, max_size=d), min_size=1, max_size=40)
)


@pytest.fixture(params=["grid", "pairwise"])
def path(request, monkeypatch):
    """Run a test on the dense-grid path and on the pairwise fallback."""
    if request.param == "pairwise":
        monkeypatch.setattr(reduce, "GRID_CELL_LIMIT", 1)
    return request.param


@settings(max_examples=60, deadline=None)
@given(rows=point_sets)
def test_minimal_and_maximal_match_brute_force(rows):
    """minimal_points / maximal_points return exactly the Pareto frontier, once each."""
    for limit in (reduce.GRID_CELL_LIMIT, 1):
        original = reduce.GRID_CELL_LIMIT
        reduce.GRID_CELL_LIMIT = limit
        try:
            points = np.array(rows)
            mins = reduce.minimal_points(points)
            maxs = reduce.maximal_points(points)
        finally:
            reduce.GRID_CELL_LIMIT = original
        assert {tuple(p) for p in mins} == brute_minimal(points) and len(mins) == len(set(map(tuple, mins)))
        assert {tuple(p) for p in maxs} == {tuple(-np.array(q)) for q in brute_minimal(-points)}


@settings(max_examples=60, deadline=None)
@given(rows=point_sets, seed=st.integers(0, 1000))
def test_dominates_any_matches_brute_force(rows, seed):
    """dominates_any(points, refs) is 'some ref is <= the point'."""
    points = np.array(rows)
    refs = np.random.default_rng(seed).integers(0, 6, size=(5, points.shape[1]))
    expected = brute_dominates(points, refs)
    assert reduce.dominates_any(points, refs).tolist() == expected
    original = reduce.GRID_CELL_LIMIT
    reduce.GRID_CELL_LIMIT = 1
    try:
        assert reduce.dominates_any(points, refs).tolist() == expected
    finally:
        reduce.GRID_CELL_LIMIT = original


def test_edge_cases(path):
    """Empty sets and zero-width projections."""
    empty = np.zeros((0, 2), dtype=int)
    assert reduce.minimal_points(empty).shape == (0, 2)
    assert reduce.dominates_any(np.array([[1, 1]]), empty).tolist() == [False]
    no_cols = np.zeros((3, 0), dtype=int)
    assert reduce.minimal_points(no_cols).shape == (1, 0)
    assert reduce.dominates_any(no_cols, np.zeros((1, 0), dtype=int)).tolist() == [True] * 3
    assert reduce.minimal_points(np.array([[2, 1], [1, 2], [2, 2], [1, 2]])).tolist() == [[1, 2], [2, 1]]
