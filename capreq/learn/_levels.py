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
