"""Exact reduction of an LP's positive samples to their distinct Pareto-minimal points.

For one capability c and one task i the paper's LP has a row `y . a_c >= b_ci` per positive team y.
Since a_c >= 0, a team that dominates another positive team componentwise (on the support of a_c)
gives a weaker row, so only the Pareto-minimal projected teams matter; the LP optimum is unchanged.
"""

from __future__ import annotations

import numpy as np

# Dense-grid cells allowed before falling back to the sort-and-filter algorithm (bool cells, so
# 4M cells is ~4 MB per pass).
GRID_LIMIT = 1 << 22


def pareto_minimal(points: np.ndarray, grid_limit: int = GRID_LIMIT) -> np.ndarray:
    """Distinct Pareto-minimal rows of `points` (n, s): rows no other row is <= componentwise.

    Works on any real values (ranks are compared, not values). Rows come back in lexicographic
    order of their coordinates, so the result is deterministic.
    """
    points = np.asarray(points)
    if points.ndim != 2:
        raise ValueError(f"points must be 2-D, got shape {points.shape}")
    n_points, n_dims = points.shape
    if n_points == 0:
        return points.copy()
    if n_dims == 0:
        return points[:1].copy()
    ranks, levels = _rank_columns(points)
    dims = tuple(len(level) for level in levels)
    if int(np.prod(dims, dtype=np.float64)) > grid_limit:
        return _minimal_by_sorting(points)
    minimal_ranks = _minimal_on_grid(ranks, dims)
    return np.column_stack([levels[k][minimal_ranks[:, k]] for k in range(n_dims)]).astype(
        points.dtype, copy=False)


def _rank_columns(points: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Per column, the rank of each value among the column's values, and the value of each rank.

    Small non-negative integers (team counts) are their own ranks, which skips np.unique.
    """
    if np.issubdtype(points.dtype, np.integer) and points.min() >= 0 and points.max() < 64:
        ranks = points.astype(np.int64, copy=False)
        tops = ranks.max(axis=0)
        return ranks, [np.arange(top + 1, dtype=points.dtype) for top in tops]
    levels, columns = [], []
    for k in range(points.shape[1]):
        level, inverse = np.unique(points[:, k], return_inverse=True)
        levels.append(level)
        columns.append(inverse.reshape(-1))
    return np.column_stack(columns).astype(np.int64), levels


def _minimal_on_grid(ranks: np.ndarray, dims: tuple[int, ...]) -> np.ndarray:
    """Minimal rank vectors via a dense grid: p is dominated iff some p - e_k is above a point."""
    occupied = np.zeros(dims, dtype=bool)
    occupied[tuple(ranks.T)] = True
    # covers[x] = some point q <= x; built by a running OR along every axis.
    covers = occupied
    for axis in range(len(dims)):
        covers = np.logical_or.accumulate(covers, axis=axis)
    dominated = np.zeros(dims, dtype=bool)
    for axis in range(len(dims)):
        target = [slice(None)] * len(dims)
        source = [slice(None)] * len(dims)
        target[axis] = slice(1, None)
        source[axis] = slice(None, -1)
        dominated[tuple(target)] |= covers[tuple(source)]
    return np.column_stack(np.nonzero(occupied & ~dominated))


def _minimal_by_sorting(points: np.ndarray) -> np.ndarray:
    """Minimal rows by repeated filtering in order of increasing row sum (for huge grids).

    The first remaining row in sum order is minimal (anything strictly below it has a smaller sum and
    was either kept, which would have removed it, or removed by a kept row that is also below it).
    """
    unique = np.unique(points, axis=0)
    remaining = unique[np.argsort(unique.sum(axis=1), kind="stable")]
    kept = []
    while len(remaining):
        head = remaining[0]
        kept.append(head)
        rest = remaining[1:]
        remaining = rest[~np.all(rest >= head, axis=1)]
    result = np.array(kept, dtype=points.dtype)
    return result[np.lexsort(result.T[::-1])]
