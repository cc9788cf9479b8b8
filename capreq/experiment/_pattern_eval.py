"""Unknown and wrong sparsity patterns in the computational evaluation (`capreq evaluate --pattern`).

Three ways to hand the learner its patterns: "given" (the true ones, or with `pattern_error` of their
entries flipped, trusted as they are), "unknown" (all True, inferred by the learner) and "flipped"
(`flip_share` of the entries flipped, then repaired by the learner). An inferred pattern is scored
against the identifiable part of the truth by F1 over pattern entries after matching rows
(`pattern_f1`): the capabilities some task requires, with the agent types some task requiring them
involves (no label says anything about a capability no task needs, or about a type that never
appears in a task needing it). `projected_f1` scores per task instead, over the agent types each
required capability has among the task's own types: the most the labels of each task can tell.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from capreq.experiment._synthetic import GroundTruth, flip_pattern

PATTERNS = ("given", "unknown", "flipped")  # evaluate(patterns=...), the CLI's --pattern
FLIP_SHARE = 0.1  # share of entries flipped in "flipped" mode


def pattern_masks(
    truth: GroundTruth, pattern: str, share: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, bool]:
    """(capability mask, requirement mask, infer_pattern) handed to the learner in one pattern mode."""
    if pattern == "unknown":
        return np.ones_like(truth.capability_mask), np.ones_like(truth.requirement_mask), True
    if share == 0:
        return truth.capability_mask, truth.requirement_mask, pattern == "flipped"
    cap = flip_pattern(truth.capability_mask, share, rng, keep_rows_nonempty=True)
    return cap, flip_pattern(truth.requirement_mask, share, rng), pattern == "flipped"


def _matched_f1(true: np.ndarray, found: np.ndarray) -> float:
    """F1 over the True entries of two bool matrices after matching rows for the largest overlap."""
    from scipy.optimize import linear_sum_assignment

    if true.sum() == 0 and found.sum() == 0:
        return 1.0
    overlap = true.astype(np.int64) @ found.T.astype(np.int64)
    rows, cols = linear_sum_assignment(-overlap)
    hits = float(overlap[rows, cols].sum())
    precision, recall = hits / max(found.sum(), 1), hits / max(true.sum(), 1)
    return 0.0 if hits == 0 else float(2 * precision * recall / (precision + recall))


def identifiable_pattern(
    truth: GroundTruth, capability_mask: np.ndarray, requirement_mask: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The part of a pattern the labels can identify: required rows, on types their tasks involve."""
    involved = np.array([space.allowed for space in truth.spaces], dtype=bool)  # (M, K)
    reachable = (requirement_mask.astype(np.int64) @ involved.astype(np.int64)) > 0  # (C, K)
    used = requirement_mask.any(axis=1)
    return (capability_mask & reachable)[used], requirement_mask[used]


def pattern_f1(truth: GroundTruth, capabilities: np.ndarray, requirements: np.ndarray) -> float:
    """F1 of the learned patterns (A and b entries of each row side by side) after matching rows.

    Both patterns are cut to their identifiable part (`identifiable_pattern`).

    Parameters
    ----------
    truth : GroundTruth
        The true A and b.
    capabilities, requirements : float arrays
        A learned (C', K) and b (C', M); a row without any required task is left out.

    Returns
    -------
    float
        2 P R / (P + R) over pattern entries, rows matched by largest overlap (Hungarian).

    Examples
    --------
    >>> import numpy as np
    >>> from capreq.experiment import case_data
    >>> truth, _ = case_data(0, 0, per_task=20)
    >>> pattern_f1(truth, truth.A, truth.b)
    1.0
    """
    true = np.hstack(identifiable_pattern(truth, truth.capability_mask, truth.requirement_mask))
    found = np.hstack(identifiable_pattern(truth, capabilities > 0, requirements > 0))
    return _matched_f1(true, found)


def projected_f1(truth: GroundTruth, capabilities: np.ndarray, requirements: np.ndarray) -> float:
    """F1 per task over its required capabilities' supports on its own agent types, pooled over tasks.

    Examples
    --------
    >>> from capreq.experiment import case_data
    >>> truth, _ = case_data(0, 0, per_task=20)
    >>> projected_f1(truth, truth.A, truth.b)
    1.0
    """
    hits = found_total = true_total = 0.0
    for task, space in enumerate(truth.spaces):
        own = np.asarray(space.allowed, dtype=bool)
        true = truth.capability_mask[truth.requirement_mask[:, task]] & own
        found = (capabilities[requirements[:, task] > 0] > 0) & own
        true, found = np.unique(true, axis=0), np.unique(found, axis=0)  # rows alike on these types merge
        if len(true) and len(found):
            from scipy.optimize import linear_sum_assignment

            overlap = true.astype(np.int64) @ found.T.astype(np.int64)
            rows, cols = linear_sum_assignment(-overlap)
            hits += float(overlap[rows, cols].sum())
        found_total += float(found.sum())
        true_total += float(true.sum())
    if hits == 0:
        return 1.0 if found_total == true_total == 0 else 0.0
    precision, recall = hits / found_total, hits / true_total
    return float(2 * precision * recall / (precision + recall))


def pattern_label(pattern: str, share: float) -> str:
    """The 'pattern error' cell of the error table: '10%', 'unknown' or '10% repaired'."""
    if pattern == "unknown":
        return "unknown"
    return f"{share:.0%}" + (" repaired" if pattern == "flipped" else "")


def pattern_summary(df: pd.DataFrame) -> list[dict]:
    """Per (case, mode, method, pattern, share) of the inferred rows: runs, error and F1 (mean, max)."""
    rows = []
    inferred = df[df["pattern"] != "given"]
    for (case, mode, method, pattern, share), sel in inferred.groupby(
        ["case", "mode", "method", "pattern", "pattern_error"]
    ):
        rows.append(
            {
                "case": int(case),
                "mode": mode,
                "method": method,
                "pattern": pattern,
                "pattern_error": float(share),
                "runs": len(sel),
                "mean_error_pct": round(100 * float(sel["error"].mean()), 4),
                "max_error_pct": round(100 * float(sel["error"].max()), 4),
                "mean_pattern_f1": round(float(sel["pattern_f1"].mean()), 3),
                "mean_projected_f1": round(float(sel["projected_f1"].mean()), 3),
                "mean_learned_capabilities": round(float(sel["n_learned_capabilities"].mean()), 2),
                "median_fit_s": round(float(sel["fit_s"].median()), 2),
            }
        )
    return rows


def pattern_markdown(df: pd.DataFrame) -> str:
    """The inferred-pattern rows as a Markdown table (error and F1), empty when there are none."""
    summary = pattern_summary(df)
    if not summary:
        return ""
    header = [
        "case",
        "mode",
        "method",
        "pattern",
        "runs",
        "mean error %",
        "max error %",
        "pattern F1",
        "projected F1",
        "capabilities learned",
        "median fit s",
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in summary:
        cells = [
            r["case"],
            r["mode"],
            r["method"],
            pattern_label(r["pattern"], r["pattern_error"]),
            r["runs"],
            f"{r['mean_error_pct']:.2f}",
            f"{r['max_error_pct']:.2f}",
            f"{r['mean_pattern_f1']:.2f}",
            f"{r['mean_projected_f1']:.2f}",
            f"{r['mean_learned_capabilities']:.1f}",
            f"{r['median_fit_s']:.1f}",
        ]
        lines.append("| " + " | ".join(map(str, cells)) + " |")
    return "\n".join(lines) + "\n"
