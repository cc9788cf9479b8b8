"""The computational evaluation of the paper (Sec. V): cases x modes x seeds x methods.

For every case and seed a ground truth is drawn (capreq.experiment._synthetic); the learner trains on
the entire configuration space ("entire") or on at most `per_task` random teams per task ("random")
and is always tested on the entire space. Prediction error = share of all configurations whose
predicted label differs from the truth. With pattern_error > 0 the learner gets sparsity patterns
with that share of entries flipped (the paper's sparsity-error experiment).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from capreq.artifacts import EVALUATION_FILES
from capreq.config import EVALUATION_MODES
from capreq.errors import CapreqError, DataError
from capreq.experiment._pattern_eval import (
    FLIP_SHARE,
    PATTERNS,
    pattern_f1,
    pattern_label,
    pattern_markdown,
    pattern_masks,
    pattern_summary,
    projected_f1,
)
from capreq.experiment._synthetic import CASES, GroundTruth, make_ground_truth
from capreq.io import write_bytes_atomic, write_parquet
from capreq.learn import CapabilityLearner
from capreq.status import SolverStatus
from capreq.viz import error_distribution, pattern_figure

MODES = EVALUATION_MODES  # train on the entire space, or on `per_task` random teams per task
# Method name -> CapabilityLearner options (the names: capreq.config.EVALUATION_METHODS).
METHODS: dict[str, dict] = {"paper": {}, "negatives": {"use_negatives": True}, "naive": {"backend": "cvxpy"}}
COLUMNS = [
    "case",
    "seed",
    "mode",
    "method",
    "pattern_error",
    "error",
    "false_positive",
    "false_negative",
    "fit_s",
    "n_train",
    "n_train_valid",
    "n_test",
    "negatives_accepted",
    "n_optimal",
    "n_capabilities",
    "status",
    "lp_rows",
    "mean_space",
    "valid_share",
    "pattern",
    "pattern_f1",
    "projected_f1",
    "n_learned_capabilities",
]
# Named option sets of evaluate() (the CLI's --preset).
PRESETS: dict[str, dict] = {
    "small": {"cases": [0, 1], "seeds": [0, 1], "modes": list(MODES), "methods": ["paper"]},
    "paper": {"cases": list(CASES), "seeds": list(range(10)), "modes": list(MODES), "methods": ["paper"]},
}


def evaluate(
    *,
    cases: Iterable[int] = tuple(CASES),
    modes: Sequence[str] = MODES,
    seeds: Iterable[int] = range(3),
    methods: Sequence[str] = ("paper",),
    pattern_errors: Sequence[float] = (0.0,),
    per_task: int = 200,
    alpha_b: float = 1.0,
    alpha_a: float = 0.25,
    progress: Callable[[str], None] | None = None,
    patterns: Sequence[str] = ("given",),
    flip_share: float = FLIP_SHARE,
) -> pd.DataFrame:
    """The paper's computational evaluation: learn each synthetic case, test on its entire space.

    For every case and seed a ground truth is drawn (`case_data`); each method learns from the
    "entire" space or a "random" subset, with the true sparsity patterns or ones with a share
    `pattern_errors` of entries flipped, and is tested on the entire space.

    Parameters
    ----------
    cases : iterable of int, default every key of CASES
        The cases of the paper's Table.
    modes : sequence of {"entire", "random"}, default both
        What the learner trains on.
    seeds : iterable of int, default range(3)
        Seeds of the ground truths (and of the random subsets).
    methods : sequence of str, default ("paper",)
        Keys of `METHODS`: "paper" (the LP), "negatives" (learning from invalid teams too),
        "naive" (the cvxpy reference).
    pattern_errors : sequence of float, default (0.0,)
        Shares of flipped entries in the patterns given to the learner.
    per_task : int, default 200
        Teams per task in "random" mode.
    alpha_b, alpha_a : float, default 1.0 and 0.25
        The learner's objective weights.
    progress : callable, optional
        Called with a line of text after each (case, seed).
    patterns : sequence of {"given", "unknown", "flipped"}, default ("given",)
        How the learner gets its patterns: "given" trusts them (with `pattern_errors` flips);
        "unknown" gives all-True masks and "flipped" masks with `flip_share` of the entries
        flipped, both with ``infer_pattern=True`` (capreq.experiment._pattern_eval).
    flip_share : float, default 0.1
        Share of flipped entries in "flipped" mode.

    Returns
    -------
    DataFrame
        One row per (case, seed, mode, method, pattern_error), columns as in COLUMNS: the
        prediction error and its false positive / negative shares, fit_s, sample counts,
        negatives accepted, LP statuses and rows, mean space size, valid share. A fit that raises
        a CapreqError gives NaN errors and ``status`` "error: <message>".

    Raises
    ------
    DataError
        When a case, mode or method is unknown or a pattern error is outside [0, 1].

    Examples
    --------
    >>> df = evaluate(cases=[0], seeds=[0], modes=["random"], per_task=20)
    >>> df[["case", "mode", "method", "n_train", "n_test", "status"]].to_dict("records")
    [{'case': 0, 'mode': 'random', 'method': 'paper', 'n_train': 160, 'n_test': 10360, 'status': 'optimal:8'}]
    >>> round(float(df["error"].iloc[0]), 4)
    0.0996
    """
    cases, seeds = list(cases), list(seeds)
    _check_choices(cases, modes, methods, pattern_errors, patterns)
    _warm_up(methods)
    rows = []
    for case in cases:
        for seed in seeds:
            truth, trains = case_data(case, seed, per_task)
            test = trains["entire"]
            for pattern, share in _pattern_runs(patterns, pattern_errors, flip_share):
                # The flip depends on (seed, case, share) only, not on which other shares run.
                flip_rng = np.random.default_rng([seed, case, round(share * 1_000_000)])
                *masks, infer = pattern_masks(truth, pattern, share, flip_rng)
                for mode in modes:
                    for method in methods:
                        learner = CapabilityLearner(
                            *masks,
                            alpha_b=alpha_b,
                            alpha_a=alpha_a,
                            on_degenerate="report",
                            infer_pattern=infer,
                            **METHODS[method],
                        )
                        row = _run_one(learner, trains[mode], test, truth)
                        rows.append(
                            {
                                "case": case,
                                "seed": seed,
                                "mode": mode,
                                "method": method,
                                "pattern_error": float(share),
                                "pattern": pattern,
                                **row,
                            }
                        )
            if progress:
                progress(f"case {case} seed {seed}: done")
    return pd.DataFrame(rows, columns=COLUMNS)


def case_data(
    case: int, seed: int, per_task: int = 200
) -> tuple[GroundTruth, dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    """The ground truth of (case, seed) and its training sets {"entire": ..., "random": ...}.

    Parameters
    ----------
    case : int
        A key of `CASES`.
    seed : int
        Seeds the ground truth and the random subset (independent streams).
    per_task : int, default 200
        Teams per task of the random subset.

    Returns
    -------
    truth : GroundTruth
        The drawn ground truth.
    trains : dict of str to (teams, tasks, valid)
        "entire": every team of every task's space; "random": at most `per_task` random teams per
        task; both with their true labels.

    Examples
    --------
    >>> truth, trains = case_data(0, 0, per_task=20)
    >>> {mode: len(teams) for mode, (teams, tasks, valid) in trains.items()}
    {'entire': 10360, 'random': 160}
    """
    gt_seq, subset_seq = np.random.SeedSequence([seed, case]).spawn(2)
    truth = make_ground_truth(case, np.random.default_rng(gt_seq))
    return truth, {
        "entire": truth.dataset(),
        "random": truth.random_subset(per_task, np.random.default_rng(subset_seq)),
    }


def _warm_up(methods: Sequence[str]) -> None:
    """Fit a tiny problem once per method so one-off imports are not timed as the first fit."""
    teams, tasks, valid = np.array([[1, 0], [0, 2]]), np.array([0, 0]), np.array([True, False])
    for method in methods:
        CapabilityLearner(np.ones((1, 2), bool), np.ones((1, 1), bool), **METHODS[method]).fit(
            teams, tasks, valid
        )


def _check_choices(
    cases: list[int],
    modes: Sequence[str],
    methods: Sequence[str],
    pattern_errors: Sequence[float],
    patterns: Sequence[str] = ("given",),
) -> None:
    """Name any unknown case, mode, method or pattern before the long loop starts."""
    for label, chosen, known in (
        ("case", cases, list(CASES)),
        ("mode", modes, list(MODES)),
        ("method", methods, list(METHODS)),
        ("pattern", patterns, list(PATTERNS)),
    ):
        unknown = [c for c in chosen if c not in known]
        if unknown:
            raise DataError(f"unknown {label}(s) {unknown}; known: {known}")
    if any(not 0 <= p <= 1 for p in pattern_errors):
        raise DataError(f"pattern errors must be shares in [0, 1], got {list(pattern_errors)}")


def _pattern_runs(
    patterns: Sequence[str], pattern_errors: Sequence[float], flip_share: float
) -> list[tuple[str, float]]:
    """(pattern mode, share of flipped entries) pairs: "given" at every pattern error, the others once."""
    shares = {"given": list(pattern_errors), "unknown": [0.0], "flipped": [flip_share]}
    return [(pattern, float(share)) for pattern in patterns for share in shares[pattern]]


def _run_one(
    learner: CapabilityLearner,
    train: tuple[np.ndarray, ...],
    test: tuple[np.ndarray, ...],
    truth: GroundTruth,
) -> dict:
    """Fit on `train`, test on `test`; the metric columns of one row."""
    teams, tasks, valid = train
    test_teams, test_tasks, test_valid = test
    base = {
        "n_train": len(teams),
        "n_train_valid": int(valid.sum()),
        "n_test": len(test_teams),
        "n_capabilities": truth.spec.n_capabilities,
        "mean_space": float(truth.space_sizes().mean()),
        "valid_share": float(test_valid.mean()),
    }
    try:
        learner.fit(teams, tasks, valid)
    except CapreqError as exc:
        return {
            **base,
            "error": np.nan,
            "false_positive": np.nan,
            "false_negative": np.nan,
            "fit_s": np.nan,
            "negatives_accepted": -1,
            "n_optimal": 0,
            "status": f"error: {exc}",
            "lp_rows": 0,
            "pattern_f1": np.nan,
            "projected_f1": np.nan,
            "n_learned_capabilities": 0,
        }
    predicted = learner.predict(test_teams, test_tasks)
    counts = pd.Series(learner.status_).value_counts()
    return {
        **base,
        "error": float(np.mean(predicted != test_valid)),
        "false_positive": float(np.mean(predicted & ~test_valid)),
        "false_negative": float(np.mean(~predicted & test_valid)),
        "fit_s": float(learner.fit_seconds_),
        "negatives_accepted": int(learner.negatives_accepted_),
        "n_optimal": int(counts.get(SolverStatus.OPTIMAL, 0)),
        "status": ",".join(f"{name}:{n}" for name, n in counts.items()),
        "lp_rows": int(sum(learner.info_.get("rows", []))),
        "pattern_f1": pattern_f1(truth, learner.capabilities_, learner.requirements_),
        "projected_f1": projected_f1(truth, learner.capabilities_, learner.requirements_),
        "n_learned_capabilities": int(learner.capabilities_.shape[0]),
    }


def _groups(df: pd.DataFrame) -> list[tuple[str, str, float]]:
    """The (mode, method, pattern_error) combinations present, in a stable order."""
    keys = df[["mode", "method", "pattern_error"]].drop_duplicates()
    order = {m: i for i, m in enumerate(MODES)}
    methods = {m: i for i, m in enumerate(pd.unique(df["method"]))}
    return sorted(map(tuple, keys.to_numpy()), key=lambda k: (k[2], order.get(k[0], 9), methods[k[1]]))


def timing_markdown(df: pd.DataFrame) -> str:
    """The paper's Table of cases with our median fit times (s) next to the paper's (Apple M1).

    Parameters
    ----------
    df : DataFrame
        The result of `evaluate` (rows with pattern error 0 are used when there are any).

    Returns
    -------
    str
        A Markdown table: one row per case, one fit-time column per (mode, method).

    Examples
    --------
    >>> df = evaluate(cases=[0], seeds=[0], modes=["random"], per_task=20)
    >>> print(timing_markdown(df).splitlines()[0])  # doctest: +NORMALIZE_WHITESPACE
    | case | M | K | C | n_s | mean space (paper) | mean space (ours) | sum n_L (ours) |
      random paper fit s | paper entire s | paper random s |
    """
    base = df[df["pattern_error"] == 0] if (df["pattern_error"] == 0).any() else df
    groups = [(mode, method) for mode, method, _ in _groups(base)]
    groups = list(dict.fromkeys(groups))
    header = [
        "case",
        "M",
        "K",
        "C",
        "n_s",
        "mean space (paper)",
        "mean space (ours)",
        "sum n_L (ours)",
        *[f"{mode} {method} fit s" for mode, method in groups],
        "paper entire s",
        "paper random s",
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for case in sorted(base["case"].unique()):
        spec, sel = CASES[int(case)], base[base["case"] == case]
        mean_space = sel["mean_space"].iloc[0]
        cells = [
            str(case),
            str(spec.n_tasks),
            str(spec.n_types),
            str(spec.n_capabilities),
            str(spec.n_s),
            f"{spec.paper_mean_space / 1000:.1f}k",
            f"{mean_space / 1000:.1f}k",
            f"{mean_space * spec.n_tasks / 1000:.0f}k",
        ]
        for mode, method in groups:
            times = sel.loc[(sel["mode"] == mode) & (sel["method"] == method), "fit_s"]
            cells.append(f"{times.median():.3f}" if len(times.dropna()) else "-")
        cells += [f"{spec.paper_entire_s:g}", f"{spec.paper_random_s:g}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def error_markdown(df: pd.DataFrame) -> str:
    """Prediction error (%) per case, mode, method and pattern error: mean, median, max over seeds.

    Parameters
    ----------
    df : DataFrame
        The result of `evaluate`.

    Returns
    -------
    str
        A Markdown table, one row per (case, mode, method, pattern error), with the mean valid
        share and the mean number of negatives accepted.

    Examples
    --------
    >>> df = evaluate(cases=[0], seeds=[0], modes=["random"], per_task=20)
    >>> print(error_markdown(df).splitlines()[2])
    | 0 | random | paper | 0% | 1 | 9.96 | 9.96 | 9.96 | 46 | 1 |
    """
    header = [
        "case",
        "mode",
        "method",
        "pattern error",
        "runs",
        "mean error %",
        "median error %",
        "max error %",
        "mean valid share %",
        "negatives accepted (mean)",
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    order = {m: i for i, m in enumerate(MODES)}
    methods = {m: i for i, m in enumerate(pd.unique(df["method"]))}
    kinds = {p: i for i, p in enumerate(PATTERNS)}
    keys = ["case", "mode", "method", "pattern_error", "pattern"]
    for (case, mode, method, share, pattern), sel in sorted(
        df.groupby(keys),
        key=lambda kv: (kv[0][0], kinds[kv[0][4]], kv[0][3], order.get(kv[0][1], 9), methods[kv[0][2]]),
    ):
        err = 100 * sel["error"]
        lines.append(
            f"| {case} | {mode} | {method} | {pattern_label(pattern, share)} | {len(sel)} | "
            f"{err.mean():.2f} | {err.median():.2f} | {err.max():.2f} | "
            f"{100 * sel['valid_share'].mean():.0f} | {sel['negatives_accepted'].mean():.0f} |"
        )
    return "\n".join(lines) + "\n"


def run_evaluation(
    out_dir: str | Path, progress: Callable[[str], None] | None = None, **options: Any
) -> tuple[pd.DataFrame, dict[str, Path]]:
    """`evaluate` (options by keyword), then write evaluation.parquet, error_distribution.png, timing.md.

    Parameters
    ----------
    out_dir : str or Path
        Where the three files go.
    progress : callable, optional
        Passed to `evaluate`.
    **options
        The options of `evaluate` (cases, modes, seeds, methods, pattern_errors, per_task,
        alpha_b, alpha_a).

    Returns
    -------
    df : DataFrame
        The result of `evaluate`.
    paths : dict of str to Path
        "table", "figure" and "timing": the files written (timing.md holds both Markdown tables).

    Raises
    ------
    DataError
        When an option is unknown to `evaluate` (see there).
    """
    out = Path(out_dir)
    df = evaluate(progress=progress, **options)
    paths = {
        "table": write_parquet(df, out / EVALUATION_FILES["table"]),
        "figure": error_distribution(df, out / EVALUATION_FILES["figure"]),
    }
    text = (
        "# Computational evaluation\n\n## Fit time (median over seeds)\n\n"
        + timing_markdown(df)
        + "\n## Prediction error\n\n"
        + error_markdown(df)
    )
    if (df["pattern"] != "given").any():  # learned patterns: their error and F1, also as JSON
        text += "\n## Learned sparsity patterns\n\n" + pattern_markdown(df)
        summary = json.dumps(pattern_summary(df), indent=2) + "\n"
        paths["pattern"] = write_bytes_atomic(out / EVALUATION_FILES["pattern"], summary.encode())
        paths["pattern_figure"] = pattern_figure(df, out / "pattern.png")
    paths["timing"] = write_bytes_atomic(out / EVALUATION_FILES["timing"], text.encode())
    return df, paths
