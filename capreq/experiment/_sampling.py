"""Random vs active team selection on the synthetic cases: the learned model's error vs labelled teams.

`sampling_curves` is ``capreq evaluate --sampling random,active``: per case and seed (the ground
truths `capreq evaluate` draws), the error over every team of every space of the learner with
negatives trained on n random teams per task, and of an `ActiveSampler`'s learner after n labelled
teams per task, at the same sizes.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from capreq.errors import DataError
from capreq.experiment._evaluate import case_data
from capreq.experiment._synthetic import GroundTruth
from capreq.io import write_parquet
from capreq.learn import ActiveSampler, CapabilityLearner

SAMPLING_SIZES = (10, 25, 50, 100, 150, 200)
STRATEGIES = ("random", "active")


def model_error(
    learner: CapabilityLearner | None, has_valid: np.ndarray, test: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> float:
    """Share of the test teams the learned A, b label wrongly (tasks with no valid team: all invalid)."""
    teams, tasks, valid = test
    if learner is None:
        return float(np.mean(valid))
    predicted = learner.predict(teams, tasks) & has_valid[tasks]
    return float(np.mean(predicted != valid))


def fit_random(
    truth: GroundTruth, per_task: int, rng: np.random.Generator
) -> tuple[CapabilityLearner | None, np.ndarray]:
    """The learner with negatives on `per_task` random teams per task (no valid team: task unfitted)."""
    teams, tasks, valid = truth.random_subset(per_task, rng)
    has_valid = np.bincount(tasks[valid], minlength=len(truth.spaces)) > 0
    if not has_valid.any():
        return None, has_valid
    mask = truth.requirement_mask & has_valid[None, :]
    learner = CapabilityLearner(truth.capability_mask, mask, use_negatives=True)
    return learner.fit(teams, tasks, valid), has_valid


def active_error(sampler: ActiveSampler, test: tuple[np.ndarray, np.ndarray, np.ndarray]) -> float:
    """The error of an ActiveSampler's learned A, b (not of its implied labels) on `test`."""
    n_tasks = len(sampler.spaces)
    return model_error(sampler.learner_, getattr(sampler, "_has_valid", np.zeros(n_tasks, bool)), test)


def sampling_curves(
    cases: Sequence[int],
    seeds: Sequence[int],
    strategies: Sequence[str] = STRATEGIES,
    sizes: Sequence[int] = SAMPLING_SIZES,
    batch: int = 5,
) -> pd.DataFrame:
    """Error of the learned model over the entire space against labelled teams per task.

    Parameters
    ----------
    cases, seeds : sequence of int
        The synthetic cases and seeds (as `capreq evaluate` draws them).
    strategies : sequence of {"random", "active"}
        Which to run, on the same ground truths.
    sizes : sequence of int
        Labelled teams per task at which the error is measured.
    batch : int, default 5
        Teams per task an active round asks (the sizes are reached in these steps).

    Returns
    -------
    DataFrame
        case, seed, strategy, per_task, error (a share).

    Raises
    ------
    DataError
        When a strategy is unknown.
    """
    unknown = sorted(set(strategies) - set(STRATEGIES))
    if unknown:
        raise DataError(f"--sampling: unknown strateg(ies) {unknown}; use {', '.join(STRATEGIES)}")
    rows = []
    for case in cases:
        for seed in seeds:
            truth, _ = case_data(case, seed)
            test = truth.dataset()
            if "random" in strategies:
                rng = np.random.default_rng([seed, 7])
                for size in sizes:
                    learner, has_valid = fit_random(truth, size, rng)
                    rows.append((case, seed, "random", size, model_error(learner, has_valid, test)))
            if "active" in strategies:
                rows.extend((case, seed, "active", n, e) for n, e in _active_curve(truth, seed, sizes, batch))
    return pd.DataFrame(rows, columns=["case", "seed", "strategy", "per_task", "error"])


def _active_curve(truth: GroundTruth, seed: int, sizes: Sequence[int], batch: int) -> list[tuple[int, float]]:
    """(size, error) of an active sampler once it has at least `size` labelled teams per task."""
    test = truth.dataset()
    n_tasks = len(truth.spaces)
    sampler = ActiveSampler(truth.spaces, truth.capability_mask, truth.requirement_mask, seed=seed)
    out: list[tuple[int, float]] = []
    pending = sorted(sizes)
    while pending:
        if sampler.done_ or sampler.n_told_ >= pending[0] * n_tasks:
            out.append((pending.pop(0), active_error(sampler, test)))
            continue
        tasks, teams = sampler.ask(batch * n_tasks)
        sampler.tell(tasks, teams, truth.labels(teams, tasks))
    return out


def sampling_markdown(curves: pd.DataFrame) -> str:
    """Mean error % per case and strategy at each size (a markdown table)."""
    table = (
        curves.groupby(["case", "strategy", "per_task"], sort=False)["error"].mean().unstack("per_task") * 100
    )
    sizes = list(table.columns)
    lines = [
        "| case | strategy | " + " | ".join(f"{s}/task" for s in sizes) + " |",
        "|---|---|" + "---|" * len(sizes),
    ]
    for (case, strategy), row in table.iterrows():
        lines.append(f"| {case} | {strategy} | " + " | ".join(f"{v:.2f}" for v in row.to_numpy()) + " |")
    return "\n".join(lines)


def run_sampling_evaluation(
    out: str | Path, cases: Sequence[int], seeds: Sequence[int], strategies: Sequence[str] = STRATEGIES
) -> dict[str, Path]:
    """`sampling_curves` written as out/sampling.parquet, out/sampling.md and out/sampling.png."""
    from capreq.viz import plot_sampling_curves

    out = Path(out)
    curves = sampling_curves(cases, seeds, strategies)
    paths = {
        "table": out / "sampling.parquet",
        "markdown": out / "sampling.md",
        "figure": out / "sampling.png",
    }
    write_parquet(curves, paths["table"])
    paths["markdown"].parent.mkdir(parents=True, exist_ok=True)
    paths["markdown"].write_text(sampling_markdown(curves) + "\n")
    plot_sampling_curves(curves, paths["figure"])
    return paths
