"""Dominance reductions for learning from negatives: Pareto-minimal/maximal team sets, domination tests.

Team counts are small integers, so the fast path paints the points into a dense boolean grid and takes
its up-closure with one cumulative OR per axis; grids above `GRID_CELL_LIMIT` cells fall back to a
chunked pairwise comparison (exact too, just slower).
"""

from __future__ import annotations

import numpy as np

GRID_CELL_LIMIT = 2_000_000  # ~2 MB of booleans; every case-study / synthetic grid (6^6) is far below
_PAIR_CHUNK = 1024


def unique_rows(points: np.ndarray) -> np.ndarray:
    """Distinct rows of an (n, d) int array (d may be 0), lexicographically sorted."""
    points = np.asarray(points, dtype=np.int64)
    if points.ndim != 2:
        raise ValueError(f"points must be 2-D, got shape {points.shape}")
    if len(points) == 0:
        return points.reshape(0, points.shape[1])
    if points.shape[1] == 0:
        return points[:1]
    return np.unique(points, axis=0)


def _grid_shape(lo: np.ndarray, hi: np.ndarray) -> tuple[int, ...] | None:
    """Shape of the dense grid spanning [lo, hi], or None when it would exceed GRID_CELL_LIMIT."""
    shape = tuple(int(s) for s in hi - lo + 1)
    cells = 1
    for size in shape:
        cells *= size
        if cells > GRID_CELL_LIMIT:
            return None
    return shape


def _up_closure(indicator: np.ndarray) -> np.ndarray:
    """Grid cells that dominate (componentwise >=) at least one marked cell."""
    closure = indicator.copy()
    for axis in range(closure.ndim):
        np.logical_or.accumulate(closure, axis=axis, out=closure)
    return closure


def _strictly_above(closure: np.ndarray) -> np.ndarray:
    """Cells p with p - e_k in the closure for some axis k: p strictly dominates a marked cell."""
    above = np.zeros_like(closure)
    for axis in range(closure.ndim):
        dst = [slice(None)] * closure.ndim
        src = [slice(None)] * closure.ndim
        dst[axis], src[axis] = slice(1, None), slice(None, -1)
        above[tuple(dst)] |= closure[tuple(src)]
    return above


def _pairwise_dominated(points: np.ndarray, refs: np.ndarray, strict: bool) -> np.ndarray:
    """(n,) bool: some ref r has r <= p (and r != p when strict); chunked to bound memory."""
    out = np.zeros(len(points), dtype=bool)
    if len(refs) == 0:
        return out
    for start in range(0, len(points), _PAIR_CHUNK):
        block = points[start : start + _PAIR_CHUNK, None, :]
        below = np.all(refs[None, :, :] <= block, axis=2)
        if strict:
            below &= np.any(refs[None, :, :] != block, axis=2)
        out[start : start + _PAIR_CHUNK] = below.any(axis=1)
    return out


def minimal_points(points: np.ndarray) -> np.ndarray:
    """Distinct Pareto-minimal rows (no other row is <= them componentwise), lexicographically sorted.

    Parameters
    ----------
    points : (n, d) int array-like
        Team counts (or any integers).

    Returns
    -------
    (m, d) int64 array
        The rows no other row is componentwise <=, each once.

    Examples
    --------
    >>> import numpy as np
    >>> points = np.array([[2, 0], [1, 1], [2, 1], [0, 3], [1, 1]])
    >>> minimal_points(points).tolist()
    [[0, 3], [1, 1], [2, 0]]
    """
    points = np.asarray(points, dtype=np.int64)
    if len(points) <= 1 or points.shape[1] == 0:
        return unique_rows(points)
    lo = points.min(axis=0)
    shape = _grid_shape(lo, points.max(axis=0))
    if shape is None:
        uniq = unique_rows(points)
        return uniq[~_pairwise_dominated(uniq, uniq, strict=True)]
    # painting the grid also removes duplicates, so no (slow, row-wise) np.unique is needed
    grid = np.zeros(shape, dtype=bool)
    grid[tuple((points - lo).T)] = True
    return np.argwhere(grid & ~_strictly_above(_up_closure(grid))) + lo


def maximal_points(points: np.ndarray) -> np.ndarray:
    """Distinct Pareto-maximal rows: no other row is >= them componentwise.

    Parameters
    ----------
    points : (n, d) int array-like
        Team counts (or any integers).

    Returns
    -------
    (m, d) int64 array
        The rows no other row is componentwise >=, each once (in reverse lexicographic order).

    Examples
    --------
    >>> import numpy as np
    >>> points = np.array([[2, 0], [1, 1], [2, 1], [0, 3], [1, 1]])
    >>> maximal_points(points).tolist()
    [[2, 1], [0, 3]]
    """
    points = np.asarray(points, dtype=np.int64)
    return -minimal_points(-points)


def dominates_any(points: np.ndarray, refs: np.ndarray) -> np.ndarray:
    """Whether each row of `points` is >= (componentwise) at least one row of `refs`.

    Parameters
    ----------
    points : (n, d) int array-like
        The rows to test.
    refs : (r, d) int array-like
        The reference rows (none: nothing is dominated).

    Returns
    -------
    (n,) bool array
        True where some reference row is <= the point in every coordinate.

    Examples
    --------
    >>> import numpy as np
    >>> dominates_any(np.array([[2, 2], [0, 1], [1, 1]]), np.array([[1, 1], [3, 0]])).tolist()
    [True, False, True]
    """
    points = np.asarray(points, dtype=np.int64)
    refs = np.asarray(refs, dtype=np.int64)
    if len(refs) == 0 or len(points) == 0:
        return np.zeros(len(points), dtype=bool)
    if points.shape[1] == 0:
        return np.ones(len(points), dtype=bool)
    lo = np.minimum(points.min(axis=0), refs.min(axis=0))
    shape = _grid_shape(lo, np.maximum(points.max(axis=0), refs.max(axis=0)))
    if shape is None:
        return _pairwise_dominated(points, minimal_points(refs), strict=False)
    grid = np.zeros(shape, dtype=bool)
    grid[tuple((refs - lo).T)] = True
    return _up_closure(grid)[tuple((points - lo).T)]
