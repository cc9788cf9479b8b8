"""The smallest pattern that cuts what the search's rows cut: merge rows across tasks, drop entries.

The search (capreq.learn._pattern_search) adds rows task by task, so one capability required by several
tasks comes out as one row per task, each on the agent types its task involves, and a row can keep an
agent type or a task that the other rows make redundant. Those rows fit the labels as well as the true
pattern, so the label error is tiny while the pattern is larger than it needs to be. `consolidate`
applies Occam's razor under a hard constraint: every invalid team some row cuts stays cut (by a row its
task requires, by the same margin) and every valid team stays accepted. Moves, each taken only when it
shrinks the pattern (entries of A plus entries of b):

1. merge two rows into one on the union of their supports and tasks (a hard row LP);
2. drop a task from a row when the task's other rows cut everything this row cut for it;
3. drop an agent type from a row when the row LP on the smaller support still cuts what it cut.
"""

from __future__ import annotations

import numpy as np

from capreq.learn._pattern import PatternData, cuts, reduce_samples, row_lp

EXACT_MARGIN = 1e-6  # exact_reduction: a true row cuts an invalid team this far below its threshold


def consolidate(
    data: PatternData, rows: np.ndarray, requirement: np.ndarray, margin: float
) -> tuple[np.ndarray, np.ndarray]:
    """Shrink (rows, requirement) while every negative cut stays cut (see the module docstring)."""
    rows, requirement = rows.copy(), requirement.copy()
    target = _covered(data, rows, requirement, margin)
    changed = True
    while changed:
        changed = False
        merged = _merge_once(data, rows, requirement, target, margin)
        if merged is not None:
            rows, requirement = merged
            changed = True
            continue
        dropped = _drop_tasks(data, rows, requirement, target, margin)
        if dropped is not None:
            requirement = dropped
            changed = True
            continue
        thinned = _drop_types(data, rows, requirement, target, margin)
        if thinned is not None:
            rows = thinned
            changed = True
    keep = requirement.any(axis=1)
    return rows[keep], requirement[keep]


def _covered(data: PatternData, rows: np.ndarray, requirement: np.ndarray, margin: float) -> list[np.ndarray]:
    """Per task, the negatives some row the task requires cuts by `margin`."""
    out = [np.zeros(len(neg), dtype=bool) for neg in data.negatives]
    for row, req in zip(rows, requirement, strict=True):
        for task, cut in enumerate(cuts(data, row, margin)):
            if req[task]:
                out[task] |= cut
    return out


def _keeps(
    data: PatternData, rows: np.ndarray, requirement: np.ndarray, target: list[np.ndarray], margin: float
) -> bool:
    """Does the pattern still cut every negative in `target`?"""
    now = _covered(data, rows, requirement, margin)
    return all(not np.any(t & ~n) for t, n in zip(target, now, strict=True))


def _row_duty(data: PatternData, row: np.ndarray, tasks: np.ndarray, margin: float) -> list[np.ndarray]:
    """Per task, the negatives `row` cuts for the tasks it is required by (indices)."""
    cut = cuts(data, row, margin)
    return [np.flatnonzero(c) if tasks[i] else np.zeros(0, np.int64) for i, c in enumerate(cut)]


def _merge_once(
    data: PatternData,
    rows: np.ndarray,
    requirement: np.ndarray,
    target: list[np.ndarray],
    margin: float,
) -> tuple[np.ndarray, np.ndarray] | None:
    """The merge of two rows that saves most entries and keeps every cut, or None."""
    support = rows > 0
    size = support.sum(axis=1) + requirement.sum(axis=1)
    pairs = []
    for r in range(len(rows)):
        for s in range(r + 1, len(rows)):
            if not np.any(support[r] & support[s]):
                continue  # rows on disjoint types are different capabilities
            union = support[r] | support[s]
            saved = int(size[r] + size[s] - union.sum() - (requirement[r] | requirement[s]).sum())
            if saved > 0:
                pairs.append((saved, r, s))
    for _, r, s in sorted(pairs, key=lambda p: -p[0]):
        union, tasks = support[r] | support[s], requirement[r] | requirement[s]
        duty_r = _row_duty(data, rows[r], requirement[r], margin)
        duty_s = _row_duty(data, rows[s], requirement[s], margin)
        active = [np.union1d(x, y) for x, y in zip(duty_r, duty_s, strict=True)]
        merged = row_lp(data, union, active, margin * 1.01, hard=True)
        if merged is None:
            continue
        new_rows = np.delete(rows, s, axis=0)
        new_req = np.delete(requirement, s, axis=0)
        new_rows[r], new_req[r] = merged, tasks
        if _keeps(data, new_rows, new_req, target, margin):
            return new_rows, new_req
    return None


def _drop_tasks(
    data: PatternData,
    rows: np.ndarray,
    requirement: np.ndarray,
    target: list[np.ndarray],
    margin: float,
) -> np.ndarray | None:
    """Requirement with one redundant (row, task) entry dropped, or None."""
    for r in np.argsort(requirement.sum(axis=1), kind="stable"):
        for task in np.flatnonzero(requirement[r]):
            trial = requirement.copy()
            trial[r, task] = False
            if _keeps(data, rows, trial, target, margin):
                return trial
    return None


def _drop_types(
    data: PatternData,
    rows: np.ndarray,
    requirement: np.ndarray,
    target: list[np.ndarray],
    margin: float,
) -> np.ndarray | None:
    """Rows with one agent type dropped from one row (re-solved on the smaller support), or None."""
    for r in range(len(rows)):
        support = rows[r] > 0
        if support.sum() <= 1:
            continue
        duty = _row_duty(data, rows[r], requirement[r], margin)
        for k in np.flatnonzero(support)[np.argsort(rows[r][support])]:  # smallest weight first
            smaller = support.copy()
            smaller[k] = False
            solved = row_lp(data, smaller, duty, margin * 1.01, hard=True)
            if solved is None:
                continue
            trial = rows.copy()
            trial[r] = solved
            if _keeps(data, trial, requirement, target, margin):
                return trial
    return None


def exact_reduction(
    teams: np.ndarray,
    tasks: np.ndarray,
    valid: np.ndarray,
    rows: np.ndarray,
    requirement: np.ndarray,
    margin: float = EXACT_MARGIN,
) -> tuple[np.ndarray, np.ndarray]:
    """A pattern no larger than (rows, requirement) that labels `teams` alike: `consolidate` on them.

    Given a model's rows (C, K) and requirement mask (C, M) and labelled teams the model labels
    right (a truth and every team of its space, say), the consolidation keeps every valid team
    accepted and every invalid team the rows cut cut, so the returned pattern labels every one of
    these teams as the model does: no labels on them can tell the two patterns apart. Rows no task
    requires are left out. The moves are greedy, so the result is small, not provably smallest.
    """
    used = np.asarray(requirement, dtype=bool).any(axis=1)
    data = reduce_samples(teams, tasks, valid, requirement.shape[1])
    return consolidate(data, np.asarray(rows, dtype=float)[used], np.asarray(requirement, bool)[used], margin)
