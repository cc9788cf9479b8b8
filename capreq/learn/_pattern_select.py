"""How many capabilities: the pattern search's rows cut back to a number chosen by held-out error.

The search (capreq.learn._pattern_search) adds rows until every invalid team it can cut is cut, so its
last rows may cut only a team or two each: rows that fit the labels and may not hold beyond them.
`row_path` orders the rows for removal (always the row whose removal leaves fewest training invalid
teams uncut, so the k-row model keeps what matters most), and `choose_n_capabilities` picks k:

1. split the labelled teams of each task with a numpy Generator (a share held out, the rest for
   training; a task too small to split stays in training);
2. search on the training part, walk its row path, and score each k by the held-out error of the
   search's own model (thresholds mid-gap, `place_thresholds`);
3. take the largest k whose held-out error is within `tolerance` of the best one: a row the training
   labels need is dropped only when the held-out teams say it hurts. A tie keeps the row: a quarter
   of the teams often holds none of the rare invalid teams a late row cuts, so a flat end of the
   curve is no evidence against it.

The learner then searches all its labelled teams and drops as many rows from the end of that
search's path as the held-out search dropped from its own: the search on all the teams sees more
invalid teams and so may need more rows, and the rows it has beyond the held-out search's are of
the kind the held-out curve kept.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from capreq.errors import DataError
from capreq.learn._pattern import PatternData, cuts, place_thresholds, reduce_samples
from capreq.learn._pattern_search import PLACEMENT_MARGIN, PatternResult, infer_patterns
from capreq.learn._samples import predict_sparse

HOLDOUT_SHARE = 0.25  # share of each task's labelled teams held out to choose the number of capabilities
SELECT_TOLERANCE = 0.002  # a k within this held-out error (a share of the teams) of the best k is as good
PATH_MARGIN = 1e-3  # a training invalid team counts as cut when a row is this far below its threshold


@dataclass
class Selection:
    """The chosen number of capabilities and the held-out error of every k tried."""

    n_capabilities: int
    heldout_error: dict[int, float]
    n_heldout: int

    @property
    def dropped(self) -> int:
        """Rows of the held-out search's path left out (0: all kept)."""
        return len(self.heldout_error) - self.n_capabilities


def check_n_capabilities(value: object) -> None:
    """Raise DataError unless `value` is None, "auto" or a positive int."""
    if value is None or value == "auto":
        return
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise DataError(f"n_capabilities must be None, 'auto' or a positive integer, got {value!r}")


def row_path(data: PatternData, rows: np.ndarray, requirement: np.ndarray) -> list[int]:
    """Row indices in the order they are kept: the last is removed first (fewest teams left uncut)."""
    alive = list(range(len(rows)))
    removed: list[int] = []
    cut = [
        [c & requirement[r, task] for task, c in enumerate(cuts(data, rows[r], PATH_MARGIN))]
        for r in range(len(rows))
    ]
    while len(alive) > 1:
        losses = []
        for r in alive:
            others = [o for o in alive if o != r]
            lost = 0
            for task in range(data.n_tasks):
                if not len(data.negatives[task]):
                    continue
                still = np.zeros(len(data.negatives[task]), dtype=bool)
                for o in others:
                    still |= cut[o][task]
                lost += int(np.sum(cut[r][task] & ~still))
            losses.append((lost, -int((rows[r] > 0).sum()), r))
        _, _, worst = min(losses)
        alive.remove(worst)
        removed.append(worst)
    return alive + removed[::-1]


def first_rows(search: PatternResult, data: PatternData, k: int) -> PatternResult:
    """The search result with only the first `k` rows of its path (all of them when k is larger)."""
    if k >= len(search.rows):
        return search
    keep = np.sort(row_path(data, search.rows, search.requirement_mask)[:k])
    return replace(
        search,
        capability_mask=search.capability_mask[keep],
        requirement_mask=search.requirement_mask[keep],
        rows=search.rows[keep],
    )


def choose_n_capabilities(
    teams: np.ndarray,
    tasks: np.ndarray,
    valid: np.ndarray,
    guess_capability: np.ndarray,
    guess_requirement: np.ndarray,
    rng: np.random.Generator,
    *,
    holdout: float = HOLDOUT_SHARE,
    tolerance: float = SELECT_TOLERANCE,
    tol: float = 1e-7,
) -> Selection:
    """Pick the number of capabilities by held-out error (see the module docstring)."""
    n_tasks = guess_requirement.shape[1]
    held = _holdout_mask(tasks, n_tasks, holdout, rng)
    if not held.any():
        raise DataError(
            "n_capabilities='auto' needs some labelled teams to hold out, and every task has too few "
            "(at least 2 per task); give n_capabilities as a number or label more teams"
        )
    train = ~held
    search = infer_patterns(
        teams[train], tasks[train], valid[train], guess_capability, guess_requirement, raise_errors=False
    )
    data = reduce_samples(teams[train], tasks[train], valid[train], n_tasks)
    order = row_path(data, search.rows, search.requirement_mask)
    errors: dict[int, float] = {}
    for k in range(1, len(order) + 1):
        keep = np.sort(order[:k])
        rows, required = search.rows[keep], search.requirement_mask[keep]
        b = place_thresholds(data, rows, required, PLACEMENT_MARGIN)
        predicted = predict_sparse(rows, b, teams[held], tasks[held], tol)
        errors[k] = float(np.mean(predicted != valid[held]))
    if not errors:  # the search found no row: nothing to choose
        return Selection(0, errors, int(held.sum()))
    return Selection(pick_k(errors, tolerance), errors, int(held.sum()))


def pick_k(errors: dict[int, float], tolerance: float) -> int:
    """The largest k whose held-out error is within `tolerance` of the best (ties keep the row).

    Examples
    --------
    >>> pick_k({1: 0.3, 2: 0.01, 3: 0.01, 4: 0.05}, 0.002)
    3
    """
    best = min(errors.values())
    return max(k for k, e in errors.items() if e <= best + tolerance)


def _holdout_mask(tasks: np.ndarray, n_tasks: int, share: float, rng: np.random.Generator) -> np.ndarray:
    """Hold out `share` of each task's labelled teams (at least one, never all: tasks of 1 stay whole)."""
    held = np.zeros(len(tasks), dtype=bool)
    for task in range(n_tasks):
        mine = np.flatnonzero(tasks == task)
        if len(mine) < 2:
            continue
        n_held = min(max(1, round(share * len(mine))), len(mine) - 1)
        held[rng.choice(mine, size=n_held, replace=False)] = True
    return held


def limit_rows(
    search: PatternResult,
    teams: np.ndarray,
    tasks: np.ndarray,
    valid: np.ndarray,
    guesses: tuple[np.ndarray, np.ndarray],
    n_capabilities: int | str,
    rng: np.random.Generator,
    tol: float,
) -> tuple[PatternResult, dict]:
    """The full-data search cut to `n_capabilities` rows ("auto": chosen by held-out error) and a record."""
    info: dict = {"requested": n_capabilities, "searched": len(search.rows)}
    k = n_capabilities
    if n_capabilities == "auto":
        selection = choose_n_capabilities(teams, tasks, valid, *guesses, rng, tol=tol)
        # the same number of rows off the end: the full search may need more rows than the held-out one
        k = max(1, len(search.rows) - selection.dropped)
        info.update(heldout_error=selection.heldout_error, n_heldout=selection.n_heldout)
    data = reduce_samples(teams, tasks, valid, guesses[1].shape[1])
    limited = first_rows(search, data, int(k))
    info["chosen"] = len(limited.rows)
    return limited, info
