"""One capability's LP (the paper's eq. 6-12) plus soft rows that push assigned negatives below b.

    max  alpha_b/M * sum_i u_i + alpha_a * t + gap_weight * sum_{i in N} (u_i - l_i)
         - slack_penalty * sum_z s_z
    s.t. a . y  - u_i            >= 0        every Pareto-minimal positive y of task i (hard)
         a . z  - l_i - s_z      <= 0        every negative z assigned to this capability (soft)
         u_i - l_i               >= margin   every task
         sum a = 1,  t <= a_k,  a >= 0 on the mask,  u >= 0,  l free,  s >= 0

u_i is the paper's threshold b_ci (the lowest positive total), l_i the highest assigned negative total;
N are the tasks with active negative rows. gap_weight = 0 is the paper's objective plus the cuts; a
positive gap_weight also widens the gaps (max-margin style).

Rows for negatives are added incrementally and switched off by freeing their bounds, so HiGHS
re-solves from the previous basis (dual simplex warm start) instead of from scratch.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from capreq.status import SolverStatus

_INF = float("inf")


def new_highs() -> Any:
    """A silent HiGHS instance (the core class: the Python wrapper prints a banner on construction)."""
    try:
        from highspy._core import _Highs as highs_class
    except ImportError:  # pragma: no cover - layout of older/newer highspy
        from highspy import Highs as highs_class
    solver = highs_class()
    solver.setOptionValue("output_flag", False)
    return solver


class CapabilityLP:
    """The LP of one capability c over its support S_c (agent types) and tasks T_c (b_ci free)."""

    def __init__(
        self,
        support: np.ndarray,
        tasks: np.ndarray,
        n_tasks_total: int,
        positives: list[np.ndarray],
        *,
        alpha_b: float,
        alpha_a: float,
        slack_penalty: float,
        margin: float,
        gap_weight: float = 0.0,
        floor: np.ndarray | None = None,
        column_cost: np.ndarray | None = None,
    ) -> None:
        """Build the paper LP; positives[j] holds task tasks[j]'s minimal positives projected on S_c.

        `floor` (positions in the support) are the a_k that alpha_a's min runs over (default all);
        `column_cost` costs each a_k on the support (default none): a level model's shape prior.
        """
        from highspy import ObjSense

        self.support = np.asarray(support, dtype=np.int64)
        self.tasks = np.asarray(tasks, dtype=np.int64)
        self.margin = float(margin)
        self.slack_penalty = float(slack_penalty)
        self.gap_weight = float(gap_weight)
        n_a, n_b = len(self.support), len(self.tasks)
        self._task_pos = {int(t): j for j, t in enumerate(self.tasks)}
        self._u_cost = alpha_b / max(n_tasks_total, 1)
        self._t_col = n_a + 2 * n_b
        self._n_base = n_a + 2 * n_b + 1
        self._active_per_task = np.zeros(n_b, dtype=np.int64)
        self._row_task: list[int] = []
        self._row_active: list[bool] = []
        self._rows_neg: list[int] = []
        self._slack_col: list[int] = []
        self.status = SolverStatus.NO_SOLUTION  # until the first solve
        self.solver = new_highs()
        self._floor = np.arange(n_a) if floor is None else np.asarray(floor, dtype=np.int64)
        a_cost = np.zeros(n_a) if column_cost is None else -np.asarray(column_cost, dtype=float)
        costs = np.concatenate([a_cost, np.full(n_b, self._u_cost), np.zeros(n_b), [alpha_a]])
        lower = np.concatenate([np.zeros(n_a + n_b), np.full(n_b, -_INF), [0.0]])
        upper = np.concatenate([np.ones(n_a), np.full(2 * n_b, _INF), [1.0]])
        self.solver.addVars(self._n_base, lower, upper)
        self.solver.changeColsCost(self._n_base, np.arange(self._n_base, dtype=np.int32), costs)
        self.solver.changeObjectiveSense(ObjSense.kMaximize)
        self._add_base_rows(positives)

    def _add_base_rows(self, positives: list[np.ndarray]) -> None:
        """Normalisation, min over a, the gap rows and one hard row per minimal positive."""
        n_a, n_b = len(self.support), len(self.tasks)
        lows, ups, starts, idx, vals = [1.0], [1.0], [0], list(range(n_a)), [1.0] * n_a
        for k in self._floor.tolist():  # t - a_k <= 0
            starts.append(len(idx))
            lows.append(-_INF)
            ups.append(0.0)
            idx += [self._t_col, k]
            vals += [1.0, -1.0]
        for j in range(n_b):  # u_j - l_j >= margin
            starts.append(len(idx))
            lows.append(self.margin)
            ups.append(_INF)
            idx += [n_a + j, n_a + n_b + j]
            vals += [1.0, -1.0]
        for j, points in enumerate(positives):
            b_col = n_a + j
            for y in np.asarray(points, dtype=float):
                nz = np.flatnonzero(y)
                starts.append(len(idx))
                lows.append(0.0)
                ups.append(_INF)
                idx += [*nz.tolist(), b_col]
                vals += [*y[nz].tolist(), -1.0]
        self.solver.addRows(
            len(lows),
            np.array(lows),
            np.array(ups),
            len(idx),
            np.array(starts, dtype=np.int32),
            np.array(idx, dtype=np.int32),
            np.array(vals),
        )

    def add_negative(self, task: int, point: np.ndarray) -> int:
        """Add the soft row a . z <= l_task + s_z (active); returns its handle."""
        n_cols = self.solver.getNumCol()
        self.solver.addCol(-self.slack_penalty, 0.0, _INF, 0, np.array([], dtype=np.int32), np.array([]))
        point = np.asarray(point, dtype=float)
        nz = np.flatnonzero(point)
        j = self._task_pos[int(task)]
        l_col = len(self.support) + len(self.tasks) + j
        idx = np.array([*nz.tolist(), l_col, n_cols], dtype=np.int32)
        vals = np.array([*point[nz].tolist(), -1.0, -1.0])
        self.solver.addRow(-_INF, _INF, len(idx), idx, vals)
        self._rows_neg.append(self.solver.getNumRow() - 1)
        self._slack_col.append(n_cols)
        self._row_task.append(j)
        self._row_active.append(False)
        handle = len(self._rows_neg) - 1
        self.set_active(handle, True)
        return handle

    def set_active(self, handle: int, active: bool) -> None:
        """Switch a negative's row on (a . z - l - s <= 0) or off (free row)."""
        if self._row_active[handle] == active:
            return
        self._row_active[handle] = active
        self.solver.changeRowBounds(self._rows_neg[handle], -_INF, 0.0 if active else _INF)
        j = self._row_task[handle]
        before = self._active_per_task[j]
        self._active_per_task[j] += 1 if active else -1
        if self.gap_weight and (before == 0) != (self._active_per_task[j] == 0):
            # the gap term u_j - l_j counts only while task j has negatives (else l_j is unbounded)
            weight = self.gap_weight if self._active_per_task[j] else 0.0
            n_a, n_b = len(self.support), len(self.tasks)
            self.solver.changeColCost(n_a + j, self._u_cost + weight)
            self.solver.changeColCost(n_a + n_b + j, -weight)

    @property
    def n_negative_rows(self) -> int:
        """How many negative rows were ever added (active or not)."""
        return len(self._rows_neg)

    def solve(self) -> SolverStatus:
        """Run HiGHS; returns and stores the status of the solve."""
        self.solver.run()
        # a on the simplex with soft negative rows is always feasible: "unbounded or infeasible"
        # can only be unbounded
        self.status = SolverStatus.from_highs(self.solver.getModelStatus(), feasible=True)
        return self.status

    def solution(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(a on the support, u on the tasks, l on the tasks) of the last solve."""
        values = np.asarray(self.solver.getSolution().col_value, dtype=float)
        n_a, n_b = len(self.support), len(self.tasks)
        return values[:n_a], values[n_a : n_a + n_b], values[n_a + n_b : n_a + 2 * n_b]

    def penalised_objective(self) -> float:
        """Objective of the last solve, slack penalty included."""
        return float(self.solver.getInfo().objective_function_value)
