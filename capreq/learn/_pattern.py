"""Building blocks of the pattern search (capreq.learn._pattern_search): reduced samples and one-row LPs.

A capability row is a in the simplex (on a support of agent types) with one threshold per task; it keeps
every valid team at or above its task's threshold and *cuts* an invalid team that falls below it by a
margin. The search (see capreq.learn._pattern_search) adds such rows one at a time; here are the reduction
of the samples, the row LP (a truncated hinge: `grow`), the cardinality MILP that sparsifies a row
(`sparsify`: a_k <= z_k is exact on the simplex), merging rows (`merge`) and the mid-gap thresholds of
the search's own model (`place_thresholds`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from capreq.learn.negatives import dominates_any, maximal_points, minimal_points

SEARCH_MARGIN = (
    0.02  # how far below its threshold a cut negative must be during the search (capability units)
)
GROW_ROUNDS = 6  # truncated-hinge re-solves per candidate row


@dataclass
class PatternData:
    """Per task: Pareto-minimal positives, Pareto-maximal cuttable negatives, and hopeless negatives."""

    positives: list[np.ndarray]  # (p_i, K) per task
    negatives: list[np.ndarray]  # (n_i, K) per task, none dominating a positive of its task
    hopeless: list[int]  # per task: reduced negatives that dominate a positive (no monotone model cuts them)

    @property
    def n_tasks(self) -> int:
        """Number of tasks."""
        return len(self.positives)


def reduce_samples(teams: np.ndarray, tasks: np.ndarray, valid: np.ndarray, n_tasks: int) -> PatternData:
    """Per-task Pareto reduction of the labelled teams (see the module docstring, step 1)."""
    positives, negatives, hopeless = [], [], []
    n_types = teams.shape[1]
    for task in range(n_tasks):
        mine = tasks == task
        pos = (
            minimal_points(teams[mine & valid]) if np.any(mine & valid) else np.zeros((0, n_types), np.int64)
        )
        neg = (
            maximal_points(teams[mine & ~valid])
            if np.any(mine & ~valid)
            else np.zeros((0, n_types), np.int64)
        )
        bad = dominates_any(neg, pos)
        positives.append(pos)
        negatives.append(neg[~bad])
        hopeless.append(int(bad.sum()))
    return PatternData(positives, negatives, hopeless)


def row_lp(
    data: PatternData,
    support: np.ndarray,
    active: list[np.ndarray],
    margin: float,
    hard: bool = False,
) -> np.ndarray | None:
    """One capability row: a on the simplex over `support`, thresholds per task, hinge on active negatives.

    `active[i]` indexes task i's negatives to cut. With `hard`, they must all be cut (feasibility);
    otherwise the total shortfall is minimised. Returns a (K,) or None when infeasible.
    """
    from scipy.optimize import linprog

    cols = np.flatnonzero(support)
    tasks = [i for i in range(data.n_tasks) if len(data.positives[i]) and len(active[i])]
    if not tasks or not len(cols):
        return None
    pos = [data.positives[i][:, cols] for i in tasks]
    neg = [data.negatives[i][active[i]][:, cols] for i in tasks]
    n_a, n_b = len(cols), len(tasks)
    n_pos, n_neg = sum(map(len, pos)), sum(map(len, neg))
    n_s = 0 if hard else n_neg
    a_ub = np.zeros((n_pos + n_neg, n_a + n_b + n_s))
    a_ub[:n_pos, :n_a] = -np.concatenate(pos)  # -a.y + b <= 0
    a_ub[np.arange(n_pos), n_a + np.repeat(np.arange(n_b), list(map(len, pos)))] = 1.0
    a_ub[n_pos:, :n_a] = np.concatenate(neg)  # a.z - b - s <= -margin
    a_ub[n_pos + np.arange(n_neg), n_a + np.repeat(np.arange(n_b), list(map(len, neg)))] = -1.0
    if not hard:
        a_ub[n_pos + np.arange(n_neg), n_a + n_b + np.arange(n_neg)] = -1.0
    b_ub = np.concatenate([np.zeros(n_pos), np.full(n_neg, -margin)])
    cost = np.concatenate([np.zeros(n_a), np.full(n_b, -1e-4), np.ones(n_s)])
    a_eq = np.concatenate([np.ones(n_a), np.zeros(n_b + n_s)])[None, :]
    res = linprog(cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=[1.0], bounds=(0, None), method="highs")
    if res.status != 0:
        return None
    a = np.zeros(len(support))
    a[cols] = np.clip(res.x[:n_a], 0.0, None)
    return a / a.sum() if a.sum() > 0 else None


def cuts(data: PatternData, a: np.ndarray, margin: float) -> list[np.ndarray]:
    """Per task, which negatives row `a` cuts by `margin` below its tight threshold min_pos a.y."""
    out = []
    for pos, neg in zip(data.positives, data.negatives, strict=True):
        if len(pos) == 0 or len(neg) == 0:
            out.append(np.zeros(len(neg), dtype=bool))
            continue
        out.append(neg @ a <= (pos @ a).min() - margin)
    return out


def shortfall(data: PatternData, a: np.ndarray) -> list[np.ndarray]:
    """Per task, how far each negative lies above the tight threshold (<= 0: cut)."""
    return [
        (neg @ a - (pos @ a).min()) if len(pos) and len(neg) else np.full(len(neg), np.inf)
        for pos, neg in zip(data.positives, data.negatives, strict=True)
    ]


def grow(
    data: PatternData, support: np.ndarray, start: list[np.ndarray], uncut: list[np.ndarray], margin: float
) -> tuple[np.ndarray, list[np.ndarray]] | None:
    """Truncated-hinge row from an initial active set: re-solve on the negatives it nearly cuts."""
    if support.sum() == 1:  # one agent type: the simplex leaves a single row, no LP to solve
        a = support.astype(float)
        cut = cuts(data, a, margin / 2)
        return (a, cut) if any((c & u).any() for c, u in zip(cut, uncut, strict=True)) else None
    active = [np.flatnonzero(s) for s in start]
    best: tuple[np.ndarray, list[np.ndarray]] | None = None
    best_gain = 0
    for _ in range(GROW_ROUNDS):
        if not any(len(x) for x in active):
            break
        solved = row_lp(data, support, active, margin)
        if solved is None:
            break
        a = solved
        cut = cuts(data, a, margin / 2)
        gain = int(sum((c & u).sum() for c, u in zip(cut, uncut, strict=True)))
        if gain > best_gain:
            best, best_gain = (a, cut), gain
        # keep what it cuts or misses by under a margin, among the negatives still uncut
        near = [np.flatnonzero(u & (s <= margin)) for u, s in zip(uncut, shortfall(data, a), strict=True)]
        if all(np.array_equal(n, x) for n, x in zip(near, active, strict=True)):
            break
        active = near
    return best


def sparsify(
    data: PatternData, a: np.ndarray, cut: list[np.ndarray], weights: np.ndarray, margin: float
) -> np.ndarray:
    """Fewest (weighted) agent types with which a row on the simplex still cuts `cut` (a MILP, a_k <= z_k)."""
    from scipy.optimize import Bounds, LinearConstraint, milp

    n_types = len(a)
    tasks = [i for i in range(data.n_tasks) if cut[i].any()]
    n_b = len(tasks)
    n_var = 2 * n_types + n_b  # a, z, b
    rows: list[np.ndarray] = []
    rhs_hi: list[float] = []
    for j, task in enumerate(tasks):
        groups = ((-1.0, data.positives[task], 0.0), (1.0, data.negatives[task][cut[task]], -margin))
        for sign, points, bound in groups:
            for point in points:  # -a.y + b <= 0 (positives), a.z - b <= -margin (negatives)
                row = np.zeros(n_var)
                row[:n_types], row[2 * n_types + j] = sign * point, -sign
                rows.append(row)
                rhs_hi.append(bound)
    for k in range(n_types):  # a_k - z_k <= 0
        row = np.zeros(n_var)
        row[k], row[n_types + k] = 1.0, -1.0
        rows.append(row)
        rhs_hi.append(0.0)
    simplex = np.zeros(n_var)
    simplex[:n_types] = 1.0
    cost = np.zeros(n_var)
    cost[n_types : 2 * n_types] = weights
    integrality = np.zeros(n_var)
    integrality[n_types : 2 * n_types] = 1
    upper = np.concatenate([np.ones(2 * n_types), np.full(n_b, np.inf)])
    res = milp(
        cost,
        constraints=[
            LinearConstraint(np.array(rows), -np.inf, np.array(rhs_hi)),
            LinearConstraint(simplex[None, :], 1.0, 1.0),
        ],
        integrality=integrality,
        bounds=Bounds(np.zeros(n_var), upper),
        options={"time_limit": 10.0},
    )
    if res.x is None:
        return a > 0
    return res.x[n_types : 2 * n_types] > 0.5


def merge(
    data: PatternData, rows: np.ndarray, requirement: np.ndarray, margin: float
) -> tuple[np.ndarray, np.ndarray]:
    """Merge a row into another whose support contains its own when one row can still do both jobs."""
    rows, requirement = rows.copy(), requirement.copy()
    alive = np.ones(len(rows), dtype=bool)
    for small in np.argsort((rows > 0).sum(axis=1), kind="stable"):
        for big in np.argsort(-(rows > 0).sum(axis=1), kind="stable"):
            if big == small or not alive[big] or not alive[small]:
                continue
            if np.any((rows[small] > 0) & ~(rows[big] > 0)):
                continue
            tasks = requirement[small] | requirement[big]
            active = [
                np.flatnonzero(
                    (cuts(data, rows[small], margin)[i] & requirement[small, i])
                    | (cuts(data, rows[big], margin)[i] & requirement[big, i])
                )
                if tasks[i]
                else np.zeros(0, np.int64)
                for i in range(data.n_tasks)
            ]
            merged = row_lp(data, rows[big] > 0, active, margin, hard=True)
            if merged is None:
                continue
            rows[big], requirement[big] = merged, tasks
            alive[small] = False
    return rows[alive], requirement[alive]


def place_thresholds(
    data: PatternData, rows: np.ndarray, requirement: np.ndarray, margin: float
) -> np.ndarray:
    """(C', M) b: mid-gap between the lowest positive total and the highest negative only this row cuts."""
    b = np.zeros(requirement.shape)
    for task in range(data.n_tasks):
        pos, neg = data.positives[task], data.negatives[task]
        caps = np.flatnonzero(requirement[:, task])
        if len(caps) == 0 or len(pos) == 0:
            continue
        low = pos @ rows[caps].T  # (p, r)
        tight = low.min(axis=0)
        totals = neg @ rows[caps].T if len(neg) else np.zeros((0, len(caps)))
        cut = totals <= tight - margin
        for j, cap in enumerate(caps):
            only = cut[:, j] & (cut.sum(axis=1) == 1)
            top = totals[only, j].max() if only.any() else None
            b[cap, task] = tight[j] if top is None else (tight[j] + top) / 2
    return b
