"""Level features: a type's contribution as a non-decreasing, concave function of its count.

A level model gives agent type k's j-th agent the weight w_ckj on capability c, with
w_ck1 >= w_ck2 >= ... >= w_ckL >= 0 (diminishing returns; equal weights are the cumulative model,
w_ck1 alone is "one is enough"), and every agent beyond L the last weight. Written with the
differences d_ckl = w_ckl - w_ck(l+1) >= 0 (d_ckL = w_ckL), the contribution is

    g_ck(y) = sum_{l < L} d_ckl * min(y, l) + d_ckL * y,

a non-negative combination of features that are non-decreasing in y. So the fit is the paper's LP
(or the learner with negatives) over one column per (type, level) with a >= 0: still one LP per
capability, the Pareto reduction still exact, and the shape constraint is just non-negativity. The
columns min(y, l), l < L, cost `level_penalty` per unit (the penalty on the differences between a
type's level weights, which keeps the model cumulative unless the data say otherwise), and
alpha_a's min runs over each type's first level w_ck1 = sum_l d_ckl through its cumulative column.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from capreq.model import level_capability


@dataclass(frozen=True)
class LevelColumns:
    """The (type, level) columns of a level fit: L_k levels for agent type k."""

    n_levels: np.ndarray  # (K,) int, L_k >= 1: the largest count of type k in the training teams

    @classmethod
    def from_teams(cls, teams: np.ndarray) -> LevelColumns:
        """L_k = the largest count of type k seen (at least 1)."""
        teams = np.asarray(teams)
        top = teams.max(axis=0) if len(teams) else np.zeros(teams.shape[1])
        return cls(np.maximum(np.rint(top).astype(np.int64), 1))

    @property
    def owner(self) -> np.ndarray:
        """(sum L_k,) the agent type of each column."""
        return np.repeat(np.arange(len(self.n_levels)), self.n_levels)

    @property
    def level(self) -> np.ndarray:
        """(sum L_k,) the level l (1-based) of each column."""
        return np.concatenate([np.arange(1, n + 1) for n in self.n_levels])

    @property
    def cumulative(self) -> np.ndarray:
        """(sum L_k,) bool: the column y_k itself (the last level of each type)."""
        return self.level == self.n_levels[self.owner]

    def features(self, teams: np.ndarray) -> np.ndarray:
        """(n, sum L_k) the columns min(y_k, l) for l < L_k and y_k for l = L_k."""
        teams = np.asarray(teams)
        values = teams[:, self.owner]
        return np.where(self.cumulative, values, np.minimum(values, self.level))

    def mask(self, capability_mask: np.ndarray) -> np.ndarray:
        """(C, sum L_k) a capability mask spread over each type's columns."""
        return np.asarray(capability_mask, dtype=bool)[:, self.owner]

    def column_cost(self, level_penalty: float) -> np.ndarray:
        """(sum L_k,) `level_penalty` on every difference column, 0 on the cumulative ones."""
        return np.where(self.cumulative, 0.0, float(level_penalty))

    def weights(self, differences: np.ndarray) -> np.ndarray:
        """(C, K, max L_k) level weights w_ckj = sum_{l >= j} d_ckl, the last one repeated beyond L_k."""
        differences = np.asarray(differences, dtype=float)
        n_caps, top = differences.shape[0], int(self.n_levels.max())
        out = np.zeros((n_caps, len(self.n_levels), top))
        start = 0
        for k, n in enumerate(self.n_levels.tolist()):
            block = differences[:, start : start + n]
            out[:, k, :n] = np.cumsum(block[:, ::-1], axis=1)[:, ::-1]
            out[:, k, n:] = out[:, k, n - 1 : n]
            start += n
        return out


def cumulative_levels(capabilities: np.ndarray) -> np.ndarray:
    """(C, K, 1) the level weights of a cumulative model A (every agent adds a_ck)."""
    return np.asarray(capabilities, dtype=float)[:, :, None]


class FitShape:
    """How the fit's columns relate to agent types: one per type (counts) or per (type, level)."""

    def __init__(self, columns: LevelColumns | None, level_penalty: float) -> None:
        """`columns` None: the counts model (every hook is the identity)."""
        self.columns = columns
        self.floor = None if columns is None else columns.cumulative
        self.column_cost = None if columns is None else columns.column_cost(level_penalty)

    def negative_options(self) -> dict[str, Any]:
        """The shape's keywords of fit_with_negatives (none for counts)."""
        if self.columns is None:
            return {}
        # the cumulative columns y_k also determine the min(y_k, l) ones: the dominance key
        return {"floor": self.floor, "column_cost": self.column_cost, "dominance_key": self.floor}

    def teams(self, teams: np.ndarray) -> np.ndarray:
        """The fit's feature matrix."""
        return teams if self.columns is None else self.columns.features(teams)

    def mask(self, capability_mask: np.ndarray) -> np.ndarray:
        """The capability mask over the fit's columns."""
        return capability_mask if self.columns is None else self.columns.mask(capability_mask)

    def weights(self, fitted: np.ndarray) -> np.ndarray:
        """(C, K, L) level weights of the fitted columns."""
        return cumulative_levels(fitted) if self.columns is None else self.columns.weights(fitted)


def centre_levels(
    levels: np.ndarray,
    requirements: np.ndarray,
    teams: np.ndarray,
    tasks: np.ndarray,
    valid: np.ndarray,
    *,
    level_penalty: float,
    tol: float = 1e-7,
) -> tuple[np.ndarray, np.ndarray]:
    """A fitted level model moved to the middle of the room its training labels leave it.

    The fit maximises the thresholds, so a level step lands at the lowest count the valid teams show
    (say four agents) wherever the invalid teams would allow it lower. Per capability c, keeping the
    fit's support and every label it explains (each valid team of a task requiring c at or above
    b_ci, each invalid team c cuts below it), this LP maximises the smallest margin t between the
    teams and the thresholds, less `level_penalty` per unit of difference between a type's level
    weights (the fit's own tie-break towards cumulative weights):

        max t - level_penalty * sum_{l < L} d_cl
        s.t. f(y) . d - b_ci >= t  (valid y of task i),   b_ci - f(z) . d >= t  (z of task i c cuts),
             sum d = 1,  d >= 0

    with f the level columns of `LevelColumns`. A task whose invalid teams c cuts none keeps b_ci
    at its lowest valid total (as the fit does); a row the LP cannot improve (t <= 0) stays as fitted.

    Parameters
    ----------
    levels : (C, K, L) float array
        The fitted level weights (``CapabilityLearner.levels_``).
    requirements : (C, M) float array
        The fitted thresholds (``requirements_``; 0: not required, inf: no valid team).
    teams, tasks, valid : arrays
        The training teams (n, K), task indices (n,) and labels (n,) of the fit.
    level_penalty : float
        Cost per unit of difference (the learner's ``level_penalty``).
    tol : float, default 1e-7
        A team is at or above a threshold when its total >= b - tol.

    Returns
    -------
    (levels, requirements)
        The centred model, same shapes; it labels every training team as the fitted one does.
    """
    columns = LevelColumns.from_teams(teams)
    features = columns.features(teams).astype(float)
    totals = level_capability(levels, teams)
    out_levels, out_b = np.array(levels, dtype=float), np.array(requirements, dtype=float)
    for cap in range(levels.shape[0]):
        required = np.flatnonzero(np.isfinite(out_b[cap]) & (out_b[cap] > 0))
        support = columns.mask((np.asarray(levels)[cap] > 0).any(axis=1)[None, :])[0]
        if not len(required) or not support.any():
            continue
        groups = []
        for task in required:
            mine = np.asarray(tasks) == task
            cut = mine & ~valid & (totals[:, cap] < requirements[cap, task] - tol)
            groups.append((features[mine & valid][:, support], features[cut][:, support]))
        solved = _margin_lp(groups, columns.column_cost(level_penalty)[support])
        if solved is None:
            continue
        d = np.zeros(features.shape[1])
        d[support] = solved[0]
        weights = columns.weights(d[None, :])[0]
        out_levels[cap] = np.pad(weights, ((0, 0), (0, levels.shape[2] - weights.shape[1])), mode="edge")
        for j, task in enumerate(required):
            positive = groups[j][0] @ d[support]
            out_b[cap, task] = solved[1][j] if len(groups[j][1]) else positive.min()
    return out_levels, out_b


def _margin_lp(
    groups: list[tuple[np.ndarray, np.ndarray]], cost: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    """(d, b) of the margin LP of `centre_levels` over per-task (valid, cut) feature rows, or None."""
    from scipy.optimize import linprog  # scipy loads slowly; only the centring needs it here

    n_d, n_b = len(cost), len(groups)
    blocks, rhs = [], []
    for j, (positive, negative) in enumerate(groups):
        for sign, points in ((-1.0, positive), (1.0, negative)):
            block = np.zeros((len(points), n_d + n_b + 1))
            block[:, :n_d] = sign * points  # -f.d + b + t <= 0 (valid), f.d - b + t <= 0 (cut)
            block[:, n_d + j] = -sign
            block[:, -1] = 1.0
            blocks.append(block)
            rhs.append(np.zeros(len(points)))
    if not any(len(neg) for _, neg in groups):
        return None  # nothing cut: the fit's tight thresholds are all the labels say
    objective = np.concatenate([cost, np.zeros(n_b), [-1.0]])
    simplex = np.concatenate([np.ones(n_d), np.zeros(n_b + 1)])[None, :]
    bounds = [(0.0, None)] * (n_d + n_b) + [(None, None)]
    res = linprog(
        objective,
        A_ub=np.vstack(blocks),
        b_ub=np.concatenate(rhs),
        A_eq=simplex,
        b_eq=[1.0],
        bounds=bounds,
        method="highs",
    )
    if res.status != 0 or res.x[-1] <= 0:
        return None
    return np.clip(res.x[:n_d], 0.0, None), res.x[n_d : n_d + n_b]
