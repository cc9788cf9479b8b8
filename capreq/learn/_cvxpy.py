"""The naive cvxpy formulation of one capability LP (paper eq. 6-12) with every positive sample.

It is the baseline the reduced HiGHS LP is checked and benchmarked against: no reduction, one row
per positive team and task, b fixed to zero off the requirement pattern by equality constraints.
"""

from __future__ import annotations

import warnings

import numpy as np

from capreq.status import SolverStatus

# Preference order when the caller does not name a solver: exact simplex first, then interior point.
_PREFERRED = ("HIGHS", "CLARABEL", "SCIPY", "SCS")


def default_solver() -> str:
    """The first installed LP solver cvxpy can use, in a sensible preference order."""
    import cvxpy as cp

    installed = set(cp.installed_solvers())
    for name in _PREFERRED:
        if name in installed:
            return name
    raise RuntimeError(f"cvxpy has no LP solver installed (found {sorted(installed)})")


def solve_capability_naive(
    teams: np.ndarray,
    tasks: np.ndarray,
    support: np.ndarray,
    required: np.ndarray,
    alpha_b: float,
    alpha_a: float,
    solver: str | None = None,
) -> tuple[np.ndarray, np.ndarray, float, SolverStatus]:
    """Solve one capability LP over all positive teams; (a (K,), b (M,), objective, status).

    teams (n, K) and tasks (n,) are the positive samples only; support (K,) and required (M,) are the
    capability's rows of the A and b sparsity patterns.
    """
    import cvxpy as cp

    n_types, n_tasks = len(support), len(required)
    a = cp.Variable(n_types, nonneg=True)
    b = cp.Variable(n_tasks, nonneg=True)
    constraints = [cp.sum(a) == 1]
    if len(teams):
        constraints.append(np.asarray(teams, dtype=float) @ a >= b[np.asarray(tasks)])
    if (~support).any():
        constraints.append(a[np.flatnonzero(~support)] == 0)
    if (~required).any():
        constraints.append(b[np.flatnonzero(~required)] == 0)
    objective = alpha_b / n_tasks * cp.sum(b)
    if alpha_a > 0:
        floor = cp.Variable()
        constraints.append(floor <= a[np.flatnonzero(support)])
        objective = objective + alpha_a * floor
    problem = cp.Problem(cp.Maximize(objective), constraints)
    try:
        problem.solve(solver=solver or default_solver())
    except cp.SolverError as exc:
        warnings.warn(f"cvxpy could not solve a capability LP: {exc}", stacklevel=2)
        return np.full(n_types, np.nan), np.full(n_tasks, np.nan), float("nan"), SolverStatus.ERROR
    # sum a = 1 on a non-empty support is always feasible, so "infeasible or unbounded" is unbounded
    status = SolverStatus.from_cvxpy(problem.status, feasible=bool(support.any()))
    if status is not SolverStatus.OPTIMAL:
        return np.full(n_types, np.nan), np.full(n_tasks, np.nan), float("nan"), status
    return (np.asarray(a.value, dtype=float), np.asarray(b.value, dtype=float), float(problem.value), status)
