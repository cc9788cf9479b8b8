"""Labelled samples: validated (teams, tasks, valid) arrays, positives grouped by task, fast prediction."""

from __future__ import annotations

from typing import overload

import numpy as np

from capreq.errors import DataError
from capreq.model import DEFAULT_TOL, predict_valid


@overload
def check_samples(
    teams: np.ndarray, tasks: np.ndarray, valid: np.ndarray, n_types: int, n_tasks: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


@overload
def check_samples(
    teams: np.ndarray, tasks: np.ndarray, valid: None, n_types: int, n_tasks: int
) -> tuple[np.ndarray, np.ndarray, None]: ...


def check_samples(
    teams: np.ndarray, tasks: np.ndarray, valid: np.ndarray | None, n_types: int, n_tasks: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Validate and convert (teams (n, K) counts, tasks (n,) indices, valid (n,) bool)."""
    teams = np.asarray(teams)
    if teams.ndim != 2 or teams.shape[1] != n_types:
        raise DataError(
            f"teams must have shape (n, {n_types}) (one column per agent type), got {teams.shape}"
        )
    if teams.dtype == bool or not np.issubdtype(teams.dtype, np.number):
        raise DataError(f"teams must hold numeric counts, got dtype {teams.dtype}")
    if not np.all(np.isfinite(teams)):
        raise DataError("teams hold non-finite counts")
    negative = np.flatnonzero((teams < 0).any(axis=1))
    if len(negative):
        raise DataError(f"teams hold negative counts (first rows: {negative[:5].tolist()})")
    fractional = np.flatnonzero((teams != np.round(teams)).any(axis=1))
    if len(fractional):  # a team is a count of agents: 1.5 agents is a typo or a unit slip
        row = int(fractional[0])
        raise DataError(
            f"teams hold non-integer agent counts (first rows: {fractional[:5].tolist()}; "
            f"row {row} is {teams[row].tolist()})"
        )
    tasks = np.asarray(tasks)
    if tasks.shape != (len(teams),):
        raise DataError(f"tasks must have shape ({len(teams)},), got {tasks.shape}")
    if len(tasks) and (not np.issubdtype(tasks.dtype, np.number) or np.any(tasks != np.round(tasks))):
        raise DataError("tasks must be integer task indices")
    tasks = tasks.astype(np.int64)
    bad = np.flatnonzero((tasks < 0) | (tasks >= n_tasks))
    if len(bad):
        raise DataError(f"task index out of range [0, {n_tasks}) at rows {bad[:5].tolist()}")
    if valid is not None:
        valid = np.asarray(valid)
        if valid.shape != (len(teams),):
            raise DataError(f"valid must have shape ({len(teams)},), got {valid.shape}")
        if valid.dtype != bool:
            if not np.all(np.isin(valid, (0, 1))):
                raise DataError("valid must be boolean (or 0/1)")
            valid = valid.astype(bool)
    return teams, tasks, valid


def predict_sparse(
    capability_matrix: np.ndarray,
    requirement_matrix: np.ndarray,
    teams: np.ndarray,
    task_idx: np.ndarray,
    tol: float = DEFAULT_TOL,
) -> np.ndarray:
    """Validity of each team for its task, ``A @ y >= b[:, task] - tol``, checking only rows b_ci != 0.

    The same answer as `capreq.model.predict_valid` for counts >= 0: a row with b_ci = 0 holds
    for every team since A >= 0 and y >= 0, so task by task only the required rows are multiplied
    out (about C / 3 times less work on the synthetic cases). With a negative entry in A it falls
    back to `predict_valid`.

    Parameters
    ----------
    capability_matrix : (C, K) array-like
        A.
    requirement_matrix : (C, M) array-like
        b.
    teams : (n, K) array-like
        Agents per type of each team (>= 0).
    task_idx : (n,) int array
        Each team's task index.
    tol : float, default 1e-7
        Slack of the comparison.

    Returns
    -------
    (n,) bool array
        Whether each team is predicted valid for its task.

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[0.5, 0.5], [0.0, 1.0]])
    >>> b = np.array([[1.0, 0.0], [0.0, 1.0]])
    >>> predict_sparse(A, b, np.array([[2, 0], [2, 0], [0, 1]]), np.array([0, 1, 1])).tolist()
    [True, False, True]
    """
    capability_matrix = np.asarray(capability_matrix, dtype=float)
    if np.any(capability_matrix < 0):
        return predict_valid(capability_matrix, requirement_matrix, teams, task_idx, tol)
    teams = np.asarray(teams, dtype=float)
    task_idx = np.asarray(task_idx)
    accepted = np.ones(len(teams), dtype=bool)
    order = np.argsort(task_idx, kind="stable")
    bounds = np.searchsorted(task_idx[order], np.arange(requirement_matrix.shape[1] + 1))
    for task in range(requirement_matrix.shape[1]):
        rows = order[bounds[task] : bounds[task + 1]]
        needed = requirement_matrix[:, task]
        caps = np.flatnonzero(needed != 0)
        if len(rows) and len(caps):
            totals = teams[rows] @ capability_matrix[caps].T
            accepted[rows] = np.all(totals >= needed[caps] - tol, axis=1)
    return accepted


def group_positives(
    teams: np.ndarray, tasks: np.ndarray, valid: np.ndarray, n_tasks: int
) -> list[np.ndarray]:
    """The positive teams of every task, one (n_i, K) array per task index."""
    pos_teams, pos_tasks = teams[valid], tasks[valid]
    order = np.argsort(pos_tasks, kind="stable")
    bounds = np.searchsorted(pos_tasks[order], np.arange(n_tasks + 1))
    sorted_teams = pos_teams[order]
    return [sorted_teams[bounds[i] : bounds[i + 1]] for i in range(n_tasks)]


def bool_matrix(mask: np.ndarray, name: str) -> np.ndarray:
    """A 2-D bool pattern (0/1 accepted)."""
    arr = np.asarray(mask)
    if arr.ndim != 2:
        raise DataError(f"{name} must be 2-D (capabilities x ...), got shape {arr.shape}")
    if arr.dtype != bool:
        if not np.all(np.isin(arr, (0, 1))):
            raise DataError(f"{name} must be boolean (or 0/1)")
        arr = arr.astype(bool)
    return arr
