"""What a capability model computes a team's capability from: agent counts (``A @ y``) or level weights.

The feature names, the default prediction slack, the level features and the model-free
prediction ``A @ y >= b - tol`` that the learners call on bare matrices.
"""

from __future__ import annotations

import numpy as np

DEFAULT_TOL = 1e-7
FEATURES = ("counts", "levels")  # CapabilityModel.features: A @ y, or level weights per agent count


def level_features(teams: np.ndarray, n_levels: int) -> np.ndarray:
    """(n, K, L) per type and level j, the share of level j a team's count reaches.

    Level j < L counts once when ``y_k >= j`` (``clip(y_k - j + 1, 0, 1)``, which interpolates
    between whole counts); the last level counts every agent from the L-th on (``max(y_k - L + 1,
    0)``), so a model keeps adding its last weight beyond the counts it has seen.
    """
    teams = np.asarray(teams, dtype=float)
    steps = teams[:, :, None] - np.arange(n_levels)[None, None, :]
    features = np.clip(steps, 0.0, 1.0)
    features[:, :, -1] = np.maximum(steps[:, :, -1], 0.0)
    return features


def level_capability(levels: np.ndarray, teams: np.ndarray) -> np.ndarray:
    """(n, C) capability of each team under level weights `levels` (C, K, L).

    Agent type k adds ``levels[c, k, j - 1]`` for its j-th agent, and the last weight for every
    agent beyond L: ``levels[c, k, 0] = a_ck`` alone with equal weights is the cumulative ``A @ y``.
    """
    levels = np.asarray(levels, dtype=float)
    return np.einsum("nkl,ckl->nc", level_features(teams, levels.shape[2]), levels)


def predict_valid(
    capability_matrix: np.ndarray,
    requirement_matrix: np.ndarray,
    teams: np.ndarray,
    task_idx: np.ndarray,
    tol: float = DEFAULT_TOL,
) -> np.ndarray:
    """(n,) bool, team n valid for task task_idx[n] iff A @ y >= b[:, task] - tol on every row."""
    totals = np.asarray(teams, dtype=float) @ np.asarray(capability_matrix, dtype=float).T
    needed = np.asarray(requirement_matrix, dtype=float)[:, np.asarray(task_idx)].T
    return np.all(totals >= needed - tol, axis=1)
