"""Structural search for unknown or wrong sparsity patterns (who holds and who needs what).

With the patterns unknown, every capability LP of the paper is the same LP (and an L1 penalty does nothing,
since sum_k a_ck = 1 fixes it), so the patterns cannot come out of one convex fit. `infer_patterns` searches
for them structurally on the labelled teams, the invalid ones included (building blocks in
capreq.learn._pattern):

1. reduce: per task the Pareto-minimal valid teams and the Pareto-maximal invalid ones. An invalid team
   with at least as many agents of every type as a valid team of its task can be rejected by no model
   with A, b >= 0: it is counted as *hopeless* and the learner raises rather than pretend to fit it;
2. per task, add capability rows one at a time, as a greedy weighted set cover of its invalid teams: every
   candidate is a row LP (a truncated hinge that keeps the valid teams and cuts the invalid teams it can);
   candidates start from every support of 1, 2, 3 of the task's agent types, from all of them (then
   sparsified by a cardinality MILP) and from each row of the starting guess the task may require; the
   candidate cutting most uncut invalid teams per unit of support cost is kept. A support cost counts its
   agent types, those of the starting guess at half, so a right guess is kept and a wrong one repaired.
   Scores only fall as teams get cut, so candidates are re-evaluated lazily. Tasks are searched alone
   because a row shared across tasks too early blends two capabilities (a blend of two rows keeps every
   valid team too, and cuts the deeply invalid teams of both);
3. merge a row into one whose support holds its own when the larger row can still do both jobs: rows
   of different tasks that describe the same capability become one;
4. the learner then refits A and b on the inferred masks with its own method (`use_negatives` and so on).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import combinations

import numpy as np

from capreq.errors import DataError
from capreq.learn._pattern import (
    SEARCH_MARGIN,
    PatternData,
    cuts,
    grow,
    merge,
    place_thresholds,
    reduce_samples,
    row_lp,
    sparsify,
)
from capreq.learn._pattern_prune import consolidate
from capreq.learn._samples import predict_sparse
from capreq.status import SolverStatus

ENUMERATED_SUPPORTS = 64  # supports of 1, 2, ... types tried exhaustively per row (K = 6: sizes 1-3)
GUESS_DISCOUNT = 0.5  # support cost of an agent type the starting guess gives the row (outside it: 1)
PLACEMENT_MARGIN = 1e-3  # the search's own model: a team only one row cuts counts if this far below


class PatternNotLearnableError(DataError):
    """The labels contradict every model "valid iff A y >= b" with A, b >= 0 (no pattern can fit them)."""


@dataclass
class PatternResult:
    """Inferred masks and how the search got them.

    Attributes
    ----------
    capability_mask, requirement_mask : bool array
        The inferred patterns, (C', K) and (C', M).
    rows : (C', K) float array
        The search's own capability rows (the learner refits them).
    hopeless : list of int
        Per task, reduced invalid teams that dominate a valid team (no model can reject them).
    no_positive : list of int
        Tasks with labelled teams but no valid one (required by an extra full row; b = inf).
    uncut : int
        Reduced invalid teams, not hopeless, that no row of the search cuts.
    log : list of dict
        One entry per row added: its gain (teams cut), score and support.
    """

    capability_mask: np.ndarray
    requirement_mask: np.ndarray
    rows: np.ndarray
    hopeless: list[int]
    no_positive: list[int]
    uncut: int
    log: list[dict] = field(default_factory=list)


@dataclass
class ChosenFit:
    """The model the learner keeps after the search: its refit, or the search's own rows."""

    capabilities: np.ndarray
    requirements: np.ndarray
    objective: np.ndarray
    status: list[SolverStatus]
    info: dict


def infer_patterns(
    teams: np.ndarray,
    tasks: np.ndarray,
    valid: np.ndarray,
    guess_capability: np.ndarray,
    guess_requirement: np.ndarray,
    *,
    margin: float = SEARCH_MARGIN,
    max_rows: int | None = None,
    max_enumerated: int = ENUMERATED_SUPPORTS,
    raise_errors: bool = True,
) -> PatternResult:
    """Search for sparsity patterns that explain the labelled teams (see the module docstring).

    Parameters
    ----------
    teams, tasks, valid : arrays
        The labelled teams (n, K), their task indices (n,) and labels (n,), already checked.
    guess_capability, guess_requirement : bool arrays
        The starting guess (C, K) and (C, M); all True means nothing is known.
    margin : float, default SEARCH_MARGIN
        How far below its threshold an invalid team must fall to count as cut during the search.
    max_rows : int, optional
        The most capability rows to add (default 4 (K + M) + C).
    max_enumerated : int, default ENUMERATED_SUPPORTS
        How many small supports are tried exhaustively per row.
    raise_errors : bool, default True
        Raise PatternNotLearnableError when invalid teams dominate valid ones of their task.

    Returns
    -------
    PatternResult

    Raises
    ------
    PatternNotLearnableError
        When no labelled team is invalid, or, with `raise_errors`, when a task's labels are not
        monotone (named in the message).

    Examples
    --------
    >>> import numpy as np
    >>> teams = np.array([[2, 0], [1, 0], [0, 3], [3, 1]])  # valid iff at least 2 of type 0
    >>> valid = np.array([True, False, False, True])
    >>> result = infer_patterns(teams, np.zeros(4, int), valid, np.ones((2, 2), bool), np.ones((2, 1), bool))
    >>> result.capability_mask.tolist(), result.requirement_mask.tolist()
    ([[True, False]], [[True]])
    """
    n_tasks, n_types = guess_requirement.shape[1], teams.shape[1]
    if valid.all():
        raise PatternNotLearnableError(
            "every labelled team is valid, so nothing tells which capabilities a task needs: the "
            "sparsity patterns can only be learned from invalid teams too; label some that failed, or "
            "give the patterns (infer_pattern=False)"
        )
    data = reduce_samples(teams, tasks, valid, n_tasks)
    _check_monotone(data, raise_errors)
    weights = np.where(np.asarray(guess_capability, bool), GUESS_DISCOUNT, 1.0)
    limit = max_rows if max_rows is not None else 4 * n_types + len(guess_capability)
    rows: list[np.ndarray] = []
    requirement: list[np.ndarray] = []
    log: list[dict] = []
    uncut = 0
    for task in range(n_tasks):  # each task alone: a row shared too early blends two capabilities
        present = teams[tasks == task].max(axis=0, initial=0) > 0
        if not len(data.negatives[task]) or not present.any():
            continue
        alone = _only(data, task)
        small = _small_supports(present, max_enumerated)
        starts = _starts(alone, small, present, weights, guess_requirement)
        enumerated_size = max((int(x.sum()) for x in small), default=0)
        found, left, found_log = _lazy_greedy(alone, starts, weights, enumerated_size, margin, limit)
        rows.extend(found)
        requirement.extend(np.arange(n_tasks) == task for _ in found)
        log.extend({"task": task, **entry} for entry in found_log)
        uncut += int(sum(u.sum() for u in left))
    rows_arr = np.array(rows).reshape(-1, n_types)
    required = np.asarray(requirement).astype(bool).reshape(-1, n_tasks)
    rows_arr, required = merge(data, rows_arr, required, margin / 4)  # now share what one row can do
    rows_arr, required = consolidate(data, rows_arr, required, margin / 4)
    no_positive = [i for i in range(n_tasks) if len(data.positives[i]) == 0 and np.any(tasks == i)]
    if no_positive:  # the data says no team does these tasks: one full row with b = inf says so too
        rows_arr = np.vstack([rows_arr, np.full(n_types, 1.0 / n_types)])
        required = np.vstack([required, np.isin(np.arange(n_tasks), no_positive)])
    return PatternResult(
        capability_mask=rows_arr > 0,
        requirement_mask=required,
        rows=rows_arr,
        hopeless=data.hopeless,
        no_positive=no_positive,
        uncut=uncut,
        log=log,
    )


def _check_monotone(data: PatternData, raise_errors: bool) -> None:
    """Name the tasks whose invalid teams dominate one of their valid teams (no A, b >= 0 rejects them)."""
    bad = {task: n for task, n in enumerate(data.hopeless) if n}
    if bad and raise_errors:
        listed = ", ".join(f"task {task}: {n}" for task, n in list(bad.items())[:10])
        raise PatternNotLearnableError(
            f"invalid teams with at least as many agents of every type as a valid team of the same task "
            f"({listed}): no model 'valid iff A y >= b' with A, b >= 0 rejects them, so no sparsity "
            "pattern can be learned that fits the labels; check these labels (noise, too few trials) or "
            "use on_degenerate='report' to fit the rest and count them in info_['pattern']['hopeless']"
        )


def choose_fit(
    search: PatternResult,
    refit: object,
    teams: np.ndarray,
    tasks: np.ndarray,
    valid: np.ndarray,
    tol: float,
) -> ChosenFit:
    """Keep the learner's refit on the inferred masks unless the search's own rows reject more invalid teams.

    `refit` is a fitted CapabilityLearner (typed loosely: this module cannot import the learner).
    """
    n_tasks = search.requirement_mask.shape[1]
    data = reduce_samples(teams, tasks, valid, n_tasks)
    own_b = place_thresholds(data, search.rows, search.requirement_mask, PLACEMENT_MARGIN)
    own_b[:, search.no_positive] = np.where(search.requirement_mask[:, search.no_positive], np.inf, 0.0)
    negatives = ~valid

    def accepted(cap: np.ndarray, req: np.ndarray) -> int:
        return int(predict_sparse(cap, req, teams[negatives], tasks[negatives], tol).sum())

    refit_cap = np.asarray(refit.capabilities_)  # type: ignore[attr-defined]
    refit_req = np.asarray(refit.requirements_)  # type: ignore[attr-defined]
    # the refit's own predict: a level model's totals are not capabilities_ @ y
    refit_accepted = int(refit.predict(teams[negatives], tasks[negatives]).sum())  # type: ignore[attr-defined]
    counts = {"refit": refit_accepted, "search": accepted(search.rows, own_b)}
    use_refit = counts["refit"] <= counts["search"]
    info = {
        "model": "refit" if use_refit else "search",
        "negatives_accepted": counts,
        "n_capabilities": len(search.rows),
        "capability_mask": search.capability_mask.tolist(),
        "requirement_mask": search.requirement_mask.tolist(),
        "hopeless": search.hopeless,
        "no_positive": search.no_positive,
        "uncut": search.uncut,
        "log": search.log,
    }
    if use_refit:
        return ChosenFit(
            refit_cap,
            refit_req,
            np.asarray(refit.objective_, dtype=float),  # type: ignore[attr-defined]
            list(refit.status_),  # type: ignore[attr-defined]
            info,
        )
    n_rows = len(search.rows)
    return ChosenFit(
        search.rows.copy(), own_b, np.full(n_rows, np.nan), [SolverStatus.FEASIBLE] * n_rows, info
    )


def _small_supports(present: np.ndarray, limit: int) -> list[np.ndarray]:
    """Every support of 1, 2, 3, ... of the `present` agent types while the total stays within `limit`."""
    types = np.flatnonzero(present)
    out: list[np.ndarray] = []
    for size in range(1, len(types) + 1):
        group = list(combinations(types, size))
        if len(out) + len(group) > limit:
            break
        for combo in group:
            mask = np.zeros(len(present), dtype=bool)
            mask[list(combo)] = True
            out.append(mask)
    return out


def _only(data: PatternData, task: int) -> PatternData:
    """The reduced samples of one task (the others empty)."""
    n_types = data.positives[task].shape[1]
    empty = np.zeros((0, n_types), dtype=np.int64)
    return PatternData(
        [p if i == task else empty for i, p in enumerate(data.positives)],
        [n if i == task else empty for i, n in enumerate(data.negatives)],
        data.hopeless,
    )


def _cost(support: np.ndarray, weights: np.ndarray) -> tuple[float, np.ndarray]:
    """Cheapest weighted size of a support over the rows of the guess, and that row's weights."""
    costs = (weights * support).sum(axis=1)
    best = int(np.argmin(costs))
    return float(costs[best]), weights[best]


def _starts(
    data: PatternData,
    small: list[np.ndarray],
    present: np.ndarray,
    weights: np.ndarray,
    guess_requirement: np.ndarray,
) -> list[tuple[np.ndarray, np.ndarray | None]]:
    """Candidate starts: (support, tasks whose uncut negatives start active; None = every task)."""
    starts: list[tuple[np.ndarray, np.ndarray | None]] = [(s, None) for s in small]
    starts.append((present.copy(), None))
    for cap_row, req_row in zip(weights < 1, guess_requirement, strict=True):
        row = cap_row & present
        if row.any() and not row.all() and np.any(req_row):
            starts.append((row, np.asarray(req_row, bool)))
    return starts


def _evaluate(
    data: PatternData,
    start: tuple[np.ndarray, np.ndarray | None],
    uncut: list[np.ndarray],
    weights: np.ndarray,
    enumerated_size: int,
    margin: float,
) -> tuple[float, int, np.ndarray | None]:
    """(score, gain, row) of one start against the negatives still uncut; score = gain / support cost."""
    support, tasks = start
    active = uncut if tasks is None else [u & tasks[i] for i, u in enumerate(uncut)]
    found = grow(data, support, active, uncut, margin)
    if found is None:
        return 0.0, 0, None
    a, cut = found
    cut = [c & u for c, u in zip(cut, uncut, strict=True)]
    gain = int(sum(c.sum() for c in cut))
    if gain == 0:
        return 0.0, 0, None
    if support.sum() > enumerated_size:  # a large support: find its fewest types first
        _, row_weights = _cost(a > 0, weights)
        sparse = sparsify(data, a, cut, row_weights, margin / 2)
        refined = row_lp(data, sparse, [np.flatnonzero(c) for c in cut], margin / 2, hard=True)
        a = refined if refined is not None else a
    cost, _ = _cost(a > 0, weights)
    return gain / cost, gain, a


def _lazy_greedy(
    data: PatternData,
    starts: list[tuple[np.ndarray, np.ndarray | None]],
    weights: np.ndarray,
    enumerated_size: int,
    margin: float,
    limit: int,
) -> tuple[list[np.ndarray], list[np.ndarray], list[dict]]:
    """Greedy weighted set cover of the negatives by candidate rows, evaluated lazily.

    A candidate's score can only fall as negatives get cut, so last round's score bounds this round's:
    candidates are re-evaluated best bound first, and the first whose fresh score beats every other bound
    is taken.
    """
    uncut = [np.ones(len(neg), dtype=bool) for neg in data.negatives]
    bounds = np.full(len(starts), np.inf)
    rows: list[np.ndarray] = []
    log: list[dict] = []
    while any(u.any() for u in uncut) and len(rows) < limit:
        fresh: dict[int, tuple[float, int, np.ndarray]] = {}
        chosen = None
        while chosen is None:
            top = int(np.argmax(bounds))
            if bounds[top] <= 0:
                break
            if top in fresh:
                chosen = fresh[top]
                break
            score, gain, a = _evaluate(data, starts[top], uncut, weights, enumerated_size, margin)
            bounds[top] = score
            if a is not None:
                fresh[top] = (score, gain, a)
        if chosen is None:
            break
        score, gain, a = chosen
        uncut = [u & ~c for u, c in zip(uncut, cuts(data, a, margin / 4), strict=True)]
        rows.append(a)
        log.append({"gain": gain, "score": round(score, 3), "support": np.flatnonzero(a > 0).tolist()})
    return rows, uncut, log
