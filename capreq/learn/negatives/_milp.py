"""Exact polish: the disjunctive problem over all capabilities as one MILP (HiGHS), warm-started.

For every reduced negative r of task i and each capability c that can cut it, a binary x_rc says "c
excludes r" (big-M row), and a continuous g_r in [0, 1] lets r stay accepted at a cost:

    max  sum_c (alpha_b/M * sum_i u_ci + alpha_a * t_c) - give_up_penalty * sum_r g_r
    s.t. a_c . y - u_ci >= 0                                  every Pareto-minimal positive (hard)
         a_c . z_r - u_ci <= -margin + big_m * (1 - x_rc)     multi-candidate negatives
         a_c . z_r - u_ci <= -margin + big_m * g_r            single-candidate negatives (x = 1 - g)
         sum_c x_rc + g_r >= 1,  sum a_c = 1,  t_c <= a_ck,  a >= 0,  u >= 0

big_m = max_k z_rk + margin suffices because a_c lies on the simplex and u >= 0. Single-candidate
negatives (most of them once the domination pruning is done) need no binary. The alternating scheme's
solution is passed as the MIP start, so the MILP only has to improve on it.

The whole problem can take tens of seconds (a thousand binaries in random-200 mode), so `polish` runs
it as a large-neighbourhood search: only the tasks that still hold accepted negatives get binaries, the
capabilities they require are free, every other capability stays fixed, and negatives of other tasks
keep the capability that cuts them now (a soft row, so nothing already excluded is given away). A
neighbourhood that does not improve grows to every task sharing a free capability.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from capreq.learn.negatives._data import NegativeData
from capreq.learn.negatives._lp import new_highs
from capreq.status import SolverStatus

_INF = float("inf")


class _Columns:
    """Column bookkeeping for the MILP."""

    def __init__(self) -> None:
        """Start with no columns."""
        self.lower: list[float] = []
        self.upper: list[float] = []
        self.cost: list[float] = []
        self.integer: list[bool] = []

    def add(self, lower: float, upper: float, cost: float, integer: bool = False) -> int:
        """Append one column and return its index."""
        self.lower.append(lower)
        self.upper.append(upper)
        self.cost.append(cost)
        self.integer.append(integer)
        return len(self.cost) - 1


class _Rows:
    """Row bookkeeping (CSR) for the MILP."""

    def __init__(self) -> None:
        """Start with no rows."""
        self.lower: list[float] = []
        self.upper: list[float] = []
        self.starts: list[int] = []
        self.index: list[int] = []
        self.value: list[float] = []

    def add(self, lower: float, upper: float, index: list[int], value: list[float]) -> None:
        """Append one row."""
        self.starts.append(len(self.index))
        self.lower.append(lower)
        self.upper.append(upper)
        self.index += index
        self.value += value

    def into(self, solver: Any) -> None:
        """Add every row to the HiGHS model in one call (none: nothing to add)."""
        if not self.lower:
            return
        solver.addRows(
            len(self.lower),
            np.array(self.lower),
            np.array(self.upper),
            len(self.index),
            np.array(self.starts, dtype=np.int32),
            np.array(self.index, dtype=np.int32),
            np.array(self.value),
        )


def _build(
    data: NegativeData,
    cap: np.ndarray,
    req: np.ndarray,
    free_tasks: set[int],
    *,
    alpha_b: float,
    alpha_a: float,
    margin: float,
    give_up_penalty: float,
) -> tuple[Any, dict[tuple[int, int], int], dict[tuple[int, int], int], int]:
    """The MILP of one neighbourhood; returns (solver, a_col, u_col, n_binary)."""
    n_caps, n_tasks = data.requirement_mask.shape
    free_caps = sorted({int(c) for i in free_tasks for c in np.flatnonzero(data.requirement_mask[:, i])})
    cols, rows = _Columns(), _Rows()
    a_col: dict[tuple[int, int], int] = {}
    u_col: dict[tuple[int, int], int] = {}
    start: dict[int, float] = {}
    for c in free_caps:
        support_cols = []
        for k, cost in zip(data.supports[c], data.cost_of(c), strict=True):
            a_col[(c, k)] = cols.add(0.0, 1.0, -float(cost))
            start[a_col[(c, k)]] = cap[c, k]
            support_cols.append(a_col[(c, k)])
        floor = data.floor_of(c)
        t = cols.add(0.0, 1.0, alpha_a)
        start[t] = float(cap[c, data.supports[c][floor]].min()) if len(floor) else 0.0
        rows.add(1.0, 1.0, support_cols, [1.0] * len(support_cols))
        for j in floor.tolist():
            rows.add(-_INF, 0.0, [t, support_cols[j]], [1.0, -1.0])
        for i in data.cap_tasks[c]:
            u = u_col[(c, i)] = cols.add(0.0, _INF, alpha_b / n_tasks)
            start[u] = req[c, i]
            for y in data.min_pos[(c, i)]:
                nz = np.flatnonzero(y)
                rows.add(0.0, _INF, [support_cols[k] for k in nz] + [u], [*map(float, y[nz]), -1.0])
    is_free = np.zeros(n_caps, dtype=bool)
    is_free[free_caps] = True
    gaps = req[:, data.neg_task].T - data.neg_points @ cap.T
    cut = data.candidate & (gaps >= margin * (1 - 1e-6))
    n_binary = 0
    for r in np.flatnonzero((data.candidate & is_free).any(axis=1) & ~(cut & ~is_free).any(axis=1)):
        i = int(data.neg_task[r])
        if i in free_tasks:
            cands = np.flatnonzero(data.candidate[r] & is_free)
        else:  # outside the neighbourhood: keep the capability that cuts it now, if any
            holders = np.flatnonzero(cut[r] & is_free)
            if not len(holders):
                continue
            cands = holders[np.argmax(gaps[r, holders])][None]
        g = cols.add(0.0, 1.0, -give_up_penalty)
        start[g] = 0.0 if cut[r, cands].any() else 1.0
        cover = [g]
        chosen = cands[np.argmax(gaps[r, cands])]
        for c in cands.tolist():
            z = data.neg_points[r, data.supports[c]]
            big_m = float(z.max()) + margin
            nz = np.flatnonzero(z)
            lhs = [a_col[(c, data.supports[c][k])] for k in nz] + [u_col[(c, i)]]
            vals = [*map(float, z[nz]), -1.0]
            if len(cands) == 1:
                rows.add(-_INF, -margin, [*lhs, g], [*vals, -big_m])
                continue
            x = cols.add(0.0, 1.0, 0.0, integer=True)
            n_binary += 1
            start[x] = 1.0 if cut[r, c] and c == chosen else 0.0
            cover.append(x)
            rows.add(-_INF, big_m - margin, [*lhs, x], [*vals, big_m])
        if len(cands) > 1:
            rows.add(1.0, _INF, cover, [1.0] * len(cover))
    return _solver(cols, rows, start), a_col, u_col, n_binary


def _solver(cols: _Columns, rows: _Rows, start: dict[int, float]) -> Any:
    """A HiGHS instance holding the MILP, with the MIP start set."""
    import highspy

    solver = new_highs()
    n_cols = len(cols.cost)
    all_cols = np.arange(n_cols, dtype=np.int32)
    solver.addVars(n_cols, np.array(cols.lower), np.array(cols.upper))
    solver.changeColsCost(n_cols, all_cols, np.array(cols.cost))
    kinds = [
        highspy.HighsVarType.kInteger if flag else highspy.HighsVarType.kContinuous for flag in cols.integer
    ]
    solver.changeColsIntegrality(n_cols, all_cols, np.array(kinds))
    rows.into(solver)
    solver.changeObjectiveSense(highspy.ObjSense.kMaximize)
    values = np.zeros(n_cols)
    for j, v in start.items():
        values[j] = v
    solver.setSolution(n_cols, all_cols, values)  # the current model as MIP start
    return solver


def solve_neighbourhood(
    data: NegativeData,
    cap: np.ndarray,
    req: np.ndarray,
    free_tasks: set[int],
    *,
    alpha_b: float,
    alpha_a: float,
    margin: float,
    give_up_penalty: float,
    node_limit: int,
    rel_gap: float,
    time_limit: float,
    max_binaries: int,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Solve one neighbourhood's MILP from (cap, req); returns (A, b, info), A/b unchanged if no answer."""
    started = time.perf_counter()
    solver, a_col, u_col, n_binary = _build(
        data,
        cap,
        req,
        free_tasks,
        alpha_b=alpha_b,
        alpha_a=alpha_a,
        margin=margin,
        give_up_penalty=give_up_penalty,
    )
    if n_binary > max_binaries:  # too big to be quick; keep the current model
        return (
            cap,
            req,
            {
                "status": SolverStatus.SKIPPED.value,
                "binaries": n_binary,
                "free_tasks": len(free_tasks),
                "seconds": time.perf_counter() - started,
                "solved": False,
                "skipped": True,
            },
        )
    solver.setOptionValue("mip_max_nodes", int(node_limit))
    solver.setOptionValue("time_limit", float(time_limit))
    solver.setOptionValue("mip_rel_gap", float(rel_gap))
    solver.run()
    x = np.asarray(solver.getSolution().col_value, dtype=float)
    info = {
        "status": SolverStatus.from_highs(
            solver.getModelStatus(), has_solution=solver.getInfo().primal_solution_status == 2
        ).value,
        "binaries": n_binary,
        "free_tasks": len(free_tasks),
        "seconds": time.perf_counter() - started,
    }
    if len(x) != solver.getNumCol() or not np.all(np.isfinite(x)):
        return cap, req, {**info, "solved": False}
    new_cap, new_req = cap.copy(), req.copy()
    for (c, k), j in a_col.items():
        new_cap[c, k] = x[j]
    for (c, i), j in u_col.items():
        new_req[c, i] = x[j]
    return new_cap, new_req, {**info, "solved": True}


def cuttable_alone(data: NegativeData, r: int, c: int, margin: float) -> bool:
    """Can capability c exclude negative r by `margin` if no other negative mattered?

    max w  s.t.  a . (y - z) >= w  for every minimal positive y of r's task,  sum a = 1,  a >= 0.
    A negative inside the convex hull of its task's positives (on supp(a_c)) fails this for every c:
    no linear threshold can cut it, e.g. a valid team mislabelled as invalid.
    """
    import highspy

    i = int(data.neg_task[r])
    z = data.neg_points[r, data.supports[c]].astype(float)
    diffs = data.min_pos[(c, i)].astype(float) - z
    n_a = len(z)
    solver = new_highs()
    solver.addVars(n_a + 1, np.array([0.0] * n_a + [-_INF]), np.array([1.0] * n_a + [_INF]))
    solver.changeColCost(n_a, 1.0)
    solver.changeObjectiveSense(highspy.ObjSense.kMaximize)
    rows = _Rows()
    rows.add(1.0, 1.0, list(range(n_a)), [1.0] * n_a)
    for d in diffs:  # a . d - w >= 0
        rows.add(0.0, _INF, [*range(n_a), n_a], [*d.tolist(), -1.0])
    rows.into(solver)
    solver.run()
    if solver.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return False
    return float(solver.getInfo().objective_function_value) >= margin * (1 - 1e-6)
