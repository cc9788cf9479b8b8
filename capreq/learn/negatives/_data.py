"""Training data for learning from negatives: validation, dominance reduction, model clean-up.

Rows are reduced once, before any LP: positives to the Pareto-minimal ones per (capability, task) on
the capability's support, negatives to the Pareto-maximal ones per task (a negative dominated by
another is excluded whenever the dominating one is), and capability c is a *candidate* for negative z
only when z's projection on supp(a_c) dominates no valid team of the task (otherwise a_c . z >= b_ci
for every a_c >= 0, so c can never cut z).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from capreq.errors import DataError, InfeasibleError, UnboundedError
from capreq.learn.negatives._dominance import dominates_any, maximal_points, minimal_points


@dataclass
class NegativeData:
    """Validated training data and the reduced rows the LPs need."""

    teams: np.ndarray
    tasks: np.ndarray
    valid: np.ndarray
    capability_mask: np.ndarray
    requirement_mask: np.ndarray
    supports: list[np.ndarray]  # per capability: agent types on its mask
    cap_tasks: list[np.ndarray]  # per capability: tasks whose b_ci is free
    min_pos: dict[tuple[int, int], np.ndarray]  # (c, i) -> minimal positives projected on supports[c]
    neg_points: np.ndarray  # (R, K) Pareto-maximal negatives of each task
    neg_task: np.ndarray  # (R,)
    candidate: np.ndarray  # (R, C) bool: capability c can cut negative r
    floor: np.ndarray | None = None  # (K,) bool: columns alpha_a's min runs over (None: all)
    column_cost: np.ndarray | None = None  # (K,) cost per unit of a_k (a level model's penalty)

    def floor_of(self, c: int) -> np.ndarray:
        """Positions within supports[c] that alpha_a's min runs over."""
        if self.floor is None:
            return np.arange(len(self.supports[c]))
        return np.flatnonzero(self.floor[self.supports[c]])

    def cost_of(self, c: int) -> np.ndarray:
        """Cost per unit of each a_ck on supports[c] (zeros unless column_cost is set)."""
        if self.column_cost is None:
            return np.zeros(len(self.supports[c]))
        return np.asarray(self.column_cost, dtype=float)[self.supports[c]]


def validate(
    teams: np.ndarray,
    tasks: np.ndarray,
    valid: np.ndarray,
    capability_mask: np.ndarray,
    requirement_mask: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Coerce and check shapes and values; raise DataError naming what is wrong."""
    cap_mask = np.asarray(capability_mask, dtype=bool)
    req_mask = np.asarray(requirement_mask, dtype=bool)
    if cap_mask.ndim != 2 or req_mask.ndim != 2 or cap_mask.shape[0] != req_mask.shape[0]:
        raise DataError(
            f"capability_mask {cap_mask.shape} and requirement_mask {req_mask.shape} must be "
            "(C, K) and (C, M) with the same C"
        )
    raw = np.asarray(teams)
    if raw.ndim != 2 or raw.shape[1] != cap_mask.shape[1]:
        raise DataError(f"teams must be (n, {cap_mask.shape[1]}), got {raw.shape}")
    team_arr = np.rint(raw).astype(np.int64) if raw.size else raw.astype(np.int64)
    if raw.size and not np.allclose(raw, team_arr):
        raise DataError("teams must hold integer agent counts")
    if (team_arr < 0).any():
        raise DataError(f"teams must be >= 0; row {int(np.argwhere(team_arr < 0)[0, 0])} is negative")
    task_arr = np.asarray(tasks, dtype=np.int64).ravel()
    valid_arr = np.asarray(valid, dtype=bool).ravel()
    if not len(task_arr) == len(valid_arr) == len(team_arr):
        raise DataError(f"{len(team_arr)} teams, {len(task_arr)} tasks, {len(valid_arr)} labels")
    if len(task_arr) and (task_arr.min() < 0 or task_arr.max() >= req_mask.shape[1]):
        raise DataError(
            f"task indices must lie in [0, {req_mask.shape[1]}), got [{task_arr.min()}, {task_arr.max()}]"
        )
    for c in np.flatnonzero(~cap_mask.any(axis=1)):
        raise InfeasibleError(
            f"capability {c} is held by no agent type (its capability_mask row is "
            "empty), so sum(a_c) = 1 is infeasible"
        )
    return team_arr, task_arr, valid_arr, cap_mask, req_mask


def by_task(tasks: np.ndarray, n_tasks: int) -> list[np.ndarray]:
    """Row indices of every task (one stable sort instead of n_tasks full scans)."""
    order = np.argsort(tasks, kind="stable")
    bounds = np.searchsorted(tasks[order], np.arange(n_tasks + 1))
    return [order[bounds[i] : bounds[i + 1]] for i in range(n_tasks)]


def prepare(
    teams: np.ndarray,
    tasks: np.ndarray,
    valid: np.ndarray,
    cap_mask: np.ndarray,
    req_mask: np.ndarray,
    key: np.ndarray | None = None,
) -> NegativeData:
    """Reduce positives/negatives and find which capabilities can cut which negative.

    `key` (K,) bool marks columns that determine every other column monotonically (a level fit's
    cumulative columns y_k: its other columns are min(y_k, l)); dominance is then decided on them
    alone, which is the same order on far fewer dimensions.
    """
    keyed = _Keyed(key)
    n_caps, n_tasks = req_mask.shape
    supports = [np.flatnonzero(cap_mask[c]) for c in range(n_caps)]
    cap_tasks = [np.flatnonzero(req_mask[c]) for c in range(n_caps)]
    min_pos: dict[tuple[int, int], np.ndarray] = {}
    neg_points, neg_task, cand_blocks = [], [], []
    for i, rows in enumerate(by_task(tasks, n_tasks)):
        pos = teams[rows[valid[rows]]]
        caps = np.flatnonzero(req_mask[:, i])
        if len(caps) and not len(pos):
            raise UnboundedError(
                f"task {i} requires capabilities {caps.tolist()} but has no valid team "
                f"in the data, so b[{caps[0]}, {i}] is unbounded"
            )
        neg = keyed.reduce(teams[rows[~valid[rows]]], np.arange(teams.shape[1]), maximal_points)
        cand = np.zeros((len(neg), n_caps), dtype=bool)
        for c in caps.tolist():
            min_pos[(c, i)] = keyed.reduce(pos, supports[c], minimal_points)
            on = keyed.positions(supports[c])
            cand[:, c] = ~dominates_any(neg[:, supports[c]][:, on], min_pos[(c, i)][:, on])
        neg_points.append(neg)
        neg_task.append(np.full(len(neg), i, dtype=np.int64))
        cand_blocks.append(cand)
    return NegativeData(
        teams,
        tasks,
        valid,
        cap_mask,
        req_mask,
        supports,
        cap_tasks,
        min_pos,
        np.vstack(neg_points),
        np.concatenate(neg_task),
        np.vstack(cand_blocks),
    )


class _Keyed:
    """Dominance on the key columns of a projection (all of them without a key)."""

    def __init__(self, key: np.ndarray | None) -> None:
        """`key` (K,) bool or None."""
        self.key = None if key is None else np.asarray(key, dtype=bool)

    def positions(self, cols: np.ndarray) -> np.ndarray:
        """Positions within `cols` that are key columns."""
        return np.arange(len(cols)) if self.key is None else np.flatnonzero(self.key[cols])

    def reduce(self, points: np.ndarray, cols: np.ndarray, reduction: object) -> np.ndarray:
        """`reduction` (minimal_points or maximal_points) of points[:, cols], decided on the key."""
        projected = np.asarray(points, dtype=np.int64)[:, cols]
        if self.key is None:
            return reduction(projected)  # type: ignore[operator]
        on = self.positions(cols)
        kept = reduction(projected[:, on])  # type: ignore[operator]
        first = {tuple(row): j for j, row in reversed(list(enumerate(projected[:, on].tolist())))}
        index = [first[tuple(row)] for row in kept.tolist()]
        return projected[index].reshape(len(index), len(cols))


def clean(data: NegativeData, cap: np.ndarray, req: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Remove solver round-off: a >= 0 on the mask, rows sum to 1, b clipped to the lowest positive.

    The clip makes every training positive satisfy its constraints exactly (hard positives).
    """
    cap = np.where(data.capability_mask, np.clip(cap, 0.0, None), 0.0)
    sums = cap.sum(axis=1, keepdims=True)
    uniform = data.capability_mask / data.capability_mask.sum(axis=1, keepdims=True)
    cap = np.where(sums > 0, cap / np.where(sums > 0, sums, 1.0), uniform)
    out = np.zeros_like(req)
    for c in range(len(cap)):
        a_s = cap[c, data.supports[c]]
        for i in data.cap_tasks[c]:
            lowest = float((data.min_pos[(c, i)] @ a_s).min())
            out[c, i] = max(0.0, min(float(req[c, i]), lowest))
    return cap, out


def unexcluded(data: NegativeData, cap: np.ndarray, req: np.ndarray, margin: float) -> int:
    """Reduced negatives that some capability could cut but none excludes by margin/2."""
    gaps = margins(data, cap, req)
    cuttable = data.candidate.any(axis=1)
    return int((cuttable & (gaps.max(axis=1, initial=-np.inf) < margin / 2)).sum())


def margins(data: NegativeData, cap: np.ndarray, req: np.ndarray) -> np.ndarray:
    """(R, C) b_ci - a_c . z for every reduced negative; -inf where c cannot cut it."""
    gap = req[:, data.neg_task].T - data.neg_points @ cap.T
    return np.where(data.candidate, gap, -np.inf)


def count_accepted(
    cap: np.ndarray, req: np.ndarray, teams: np.ndarray, tasks: np.ndarray, tol: float = 1e-7
) -> int:
    """How many of the given (negative) teams the model A y >= b - tol accepts."""
    accepted = 0
    for i, rows in enumerate(by_task(np.asarray(tasks), req.shape[1])):
        caps = np.flatnonzero(req[:, i] != 0)  # rows with b_ci = 0 hold for every team (A, y >= 0)
        if not len(rows):
            continue
        if not len(caps):
            accepted += len(rows)
            continue
        totals = np.asarray(teams[rows], dtype=float) @ cap[caps].T
        accepted += int(np.all(totals >= req[caps, i] - tol, axis=1).sum())
    return accepted


def unexcluded_tasks(data: NegativeData, cap: np.ndarray, req: np.ndarray, margin: float) -> set[int]:
    """Tasks holding a cuttable negative that no capability excludes by margin/2."""
    gaps = margins(data, cap, req)
    open_rows = data.candidate.any(axis=1) & (gaps.max(axis=1, initial=-np.inf) < margin / 2)
    return {int(i) for i in np.unique(data.neg_task[open_rows])}
