"""Exact reduction of an LP's positive samples to their distinct Pareto-minimal points.

For one capability c and one task i the paper's LP has a row `y . a_c >= b_ci` per positive team y.
Since a_c >= 0, a team that dominates another positive team componentwise (on the support of a_c)
gives a weaker row, so only the Pareto-minimal projected teams matter; the LP optimum is unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse

from capreq.status import SolverStatus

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
    ranks, levels = _rank_columns(points, compress=False)
    dims = tuple(len(level) for level in levels)
    if np.prod(dims, dtype=np.float64) > grid_limit:  # gaps in the values? rank them densely
        ranks, levels = _rank_columns(points, compress=True)
        dims = tuple(len(level) for level in levels)
    if np.prod(dims, dtype=np.float64) > grid_limit:
        return _minimal_by_sorting(points)
    minimal_ranks = _minimal_on_grid(ranks, dims)
    return np.column_stack([levels[k][minimal_ranks[:, k]] for k in range(n_dims)]).astype(
        points.dtype, copy=False
    )


def _rank_columns(points: np.ndarray, compress: bool) -> tuple[np.ndarray, list[np.ndarray]]:
    """Per column, the rank of each value among the column's values, and the value of each rank.

    Unless `compress`, small non-negative integers (team counts) are their own ranks, which skips
    np.unique.
    """
    small_counts = np.issubdtype(points.dtype, np.integer) and points.min() >= 0 and points.max() < 64
    if small_counts and not compress:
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


def _minimal_on_key(points: np.ndarray, key_at: np.ndarray | None) -> np.ndarray:
    """Pareto-minimal rows, compared on the columns `key_at` when they determine the others.

    A level fit's columns min(y_k, l) are non-decreasing functions of its y_k columns, so the
    order on y alone is the order on all columns, with far fewer dimensions to compare.
    """
    if key_at is None:
        return pareto_minimal(points)
    kept = pareto_minimal(points[:, key_at])
    first = {tuple(row): j for j, row in reversed(list(enumerate(points[:, key_at].tolist())))}
    return points[[first[tuple(row)] for row in kept.tolist()]].reshape(len(kept), points.shape[1])


@dataclass
class LPBlock:
    """One capability's reduced LP in linprog form over x = (a on the support, b on T_c, t)."""

    cols: np.ndarray  # agent types of the support S_c
    cost: np.ndarray
    a_ub: sparse.csr_matrix
    a_eq: sparse.csr_matrix
    bounds: list[tuple[float | None, float | None]]
    n_rows: int  # sample rows (Pareto-minimal positives) in a_ub


def reduced_block(
    support: np.ndarray,
    required: np.ndarray,
    positives: list[np.ndarray],
    n_tasks: int,
    alpha_b: float,
    alpha_a: float,
    floor: np.ndarray | None = None,
    column_cost: np.ndarray | None = None,
    key: np.ndarray | None = None,
) -> LPBlock:
    """Build the reduced LP of one capability (rows: minimal positives of each required task).

    min -alpha_b/|M| sum b - alpha_a t + cost.a  s.t.  b_i - y.a <= 0 per kept row, t - a_k <= 0
    for k on the floor (default: the whole support), sum a = 1. A level model (capreq.learn._levels)
    floors only each type's cumulative column and costs the others (its difference penalty).
    """
    cols = np.flatnonzero(support)
    floor_at = np.arange(len(cols)) if floor is None else np.flatnonzero(np.asarray(floor)[cols])
    key_at = None if key is None else np.flatnonzero(np.asarray(key)[cols])
    tasks_on = np.flatnonzero(required)
    kept = [_minimal_on_key(positives[i][:, cols], key_at) for i in tasks_on]
    rows = np.concatenate(kept).astype(float) if kept else np.zeros((0, len(cols)))
    row_task = np.repeat(np.arange(len(tasks_on)), [len(blk) for blk in kept])
    n_a, n_b, use_floor = len(cols), len(tasks_on), alpha_a > 0 and len(floor_at) > 0
    n_var = n_a + n_b + int(use_floor)
    cost = np.zeros(n_var)
    if column_cost is not None:
        cost[:n_a] = np.asarray(column_cost, dtype=float)[cols]
    cost[n_a : n_a + n_b] = -alpha_b / n_tasks
    a_ub = np.zeros((len(rows) + (len(floor_at) if use_floor else 0), n_var))
    a_ub[: len(rows), :n_a] = -rows
    a_ub[np.arange(len(rows)), n_a + row_task] = 1.0
    if use_floor:  # t <= a_k linearises alpha_a * min_k a_ck
        cost[-1] = -alpha_a
        a_ub[len(rows) + np.arange(len(floor_at)), floor_at] = -1.0
        a_ub[len(rows) :, -1] = 1.0
    a_eq = np.zeros((1, n_var))
    a_eq[0, :n_a] = 1.0
    bounds: list[tuple[float | None, float | None]] = [(0.0, None)] * (n_a + n_b)
    bounds += [(None, None)] * int(use_floor)
    return LPBlock(cols, cost, sparse.csr_matrix(a_ub), sparse.csr_matrix(a_eq), bounds, len(rows))


def solve_blocks(blocks: list[LPBlock], n_types: int) -> list[tuple[np.ndarray, SolverStatus]]:
    """Solve the independent capability LPs; per block (a (K,), status).

    They go to HiGHS as one block-diagonal LP (one solver call instead of C: the per-call overhead
    dominates these small LPs). The problem is separable, so the joint optimum restricted to a block
    is an optimum of that block's own LP. If the joint solve is not optimal, every block is solved on
    its own so the status names the capability at fault.
    """
    if not blocks:
        return []
    joint_x, joint_status = _linprog(
        np.concatenate([blk.cost for blk in blocks]),
        sparse.block_diag([blk.a_ub for blk in blocks], format="csr"),
        sparse.block_diag([blk.a_eq for blk in blocks], format="csr"),
        [bound for blk in blocks for bound in blk.bounds],
    )
    if joint_status is not SolverStatus.OPTIMAL or joint_x is None:
        return [_split(blk, *_linprog(blk.cost, blk.a_ub, blk.a_eq, blk.bounds), n_types) for blk in blocks]
    offsets = np.cumsum([0] + [len(blk.cost) for blk in blocks])
    return [
        _split(blk, joint_x[offsets[i] : offsets[i + 1]], joint_status, n_types)
        for i, blk in enumerate(blocks)
    ]


def _linprog(
    cost: np.ndarray,
    a_ub: sparse.csr_matrix,
    a_eq: sparse.csr_matrix,
    bounds: list[tuple[float | None, float | None]],
) -> tuple[np.ndarray | None, SolverStatus]:
    """scipy's HiGHS on one LP; (x or None, status)."""
    from scipy.optimize import linprog

    has_ub = a_ub.shape[0] > 0
    result = linprog(
        cost,
        A_ub=a_ub if has_ub else None,
        b_ub=np.zeros(a_ub.shape[0]) if has_ub else None,
        A_eq=a_eq,
        b_eq=np.ones(a_eq.shape[0]),
        bounds=bounds,
        method="highs",
    )
    return result.x, SolverStatus.from_linprog(result.status)


def _split(
    block: LPBlock, x: np.ndarray | None, status: SolverStatus, n_types: int
) -> tuple[np.ndarray, SolverStatus]:
    """The full-width a of one block from its part of the solution."""
    a = np.zeros(n_types)
    if status is SolverStatus.OPTIMAL and x is not None:
        a[block.cols] = x[: len(block.cols)]
    return a, status
