"""Benchmark: the paper's LP vs learning from negatives too, on synthetic cases 0-7, clean and noisy.

    capreq bench negatives --cases 0-7 --seeds 5 --noise-seeds 3
    capreq bench negatives --case-study configs/paper_case_study.yaml \
        --labels data/paper_case_study/labels.parquet --plan

For every case and seed the ground truth is drawn exactly as `capreq evaluate` draws it (same seed
streams), both methods train through CapabilityLearner on the entire space and on 200 random teams per
task, and are tested on the entire space against the *clean* truth. Label noise is applied to the
training labels only: "bad-luck" flips 2% of all labels from valid to invalid (a valid team that failed
its trials), "symmetric" flips 2% of the labels either way. Prints markdown tables and writes
data/bench/negatives/results.parquet and summary.json.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from capreq.allocate import build_problem, plan_tables, solve_allocation
from capreq.bench._record import write_result
from capreq.config import ExperimentConfig, load_config
from capreq.experiment import GroundTruth, make_ground_truth
from capreq.io import read_parquet, write_parquet
from capreq.learn import CapabilityLearner, learn_from_labels
from capreq.model import CapabilityModel

NOISES = {"clean": None, "bad-luck 2%": "valid_to_invalid", "symmetric 2%": "both"}


def _noisy(valid: np.ndarray, kind: str | None, share: float, rng: np.random.Generator) -> np.ndarray:
    """Training labels with round(share * n) of them flipped (only valid ones for valid_to_invalid)."""
    if kind is None:
        return valid
    pool = np.flatnonzero(valid) if kind == "valid_to_invalid" else np.arange(len(valid))
    flipped = valid.copy()
    chosen = rng.choice(pool, size=min(len(pool), round(share * len(valid))), replace=False)
    flipped[chosen] = ~flipped[chosen]
    return flipped


def _one(
    truth: GroundTruth,
    train: tuple[np.ndarray, np.ndarray, np.ndarray],
    test: tuple[np.ndarray, np.ndarray, np.ndarray],
    method: str,
) -> dict[str, Any]:
    """Fit one method, test on the entire space; the metric columns."""
    learner = CapabilityLearner(
        truth.capability_mask,
        truth.requirement_mask,
        use_negatives=method == "negatives",
        on_degenerate="report",
    )
    start = time.perf_counter()
    learner.fit(*train)
    seconds = time.perf_counter() - start
    predicted = learner.predict(test[0], test[1])
    info = learner.info_.get("negatives", {})
    return {
        "error": float(np.mean(predicted != test[2])),
        "false_positive": float(np.mean(predicted & ~test[2])),
        "false_negative": float(np.mean(~predicted & test[2])),
        "fit_s": seconds,
        "negatives_accepted": int(learner.negatives_accepted_),
        "given_up": int(info.get("given_up", 0)),
        "rounds": int(info.get("rounds", 0)),
        "milp_neighbourhoods": len(info.get("milp", {}).get("neighbourhoods", [])),
    }


def run(
    cases: list[int],
    seeds: int,
    noise_seeds: int,
    share: float = 0.02,
    per_task: int = 200,
    progress: Callable[[str], None] = print,
) -> pd.DataFrame:
    """One row per (case, seed, mode, noise, method)."""
    rows = []
    for case in cases:
        for seed in range(seeds):
            gt_seq, subset_seq, _ = np.random.SeedSequence([seed, case]).spawn(3)
            truth = make_ground_truth(case, np.random.default_rng(gt_seq))
            test = truth.dataset()
            trains = {
                "entire": test,
                "random": truth.random_subset(per_task, np.random.default_rng(subset_seq)),
            }
            for noise, kind in NOISES.items():
                if kind is not None and seed >= noise_seeds:
                    continue
                for mode, (teams, tasks, valid) in trains.items():
                    labels = _noisy(valid, kind, share, np.random.default_rng([seed, case, 7]))
                    for method in ("paper", "negatives"):
                        row = _one(truth, (teams, tasks, labels), test, method)
                        rows.append(
                            {
                                "case": case,
                                "seed": seed,
                                "mode": mode,
                                "noise": noise,
                                "method": method,
                                "n_train": len(teams),
                                **row,
                            }
                        )
            progress(f"case {case} seed {seed} done")
    return pd.DataFrame(rows)


def error_table(df: pd.DataFrame, noise: str = "clean") -> str:
    """Mean error (%) and median fit time per case and mode, both methods side by side."""
    sel = df[df["noise"] == noise]
    lines = [
        "| case | mode | runs | paper error % | negatives error % | negatives max error % | "
        "paper fit s | negatives fit s | time ratio | negatives accepted (paper / ours) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (case, mode), group in sel.groupby(["case", "mode"], sort=True):
        paper, ours = group[group["method"] == "paper"], group[group["method"] == "negatives"]
        ratio = ours["fit_s"].median() / paper["fit_s"].median()
        lines.append(
            f"| {case} | {mode} | {len(ours)} | {100 * paper['error'].mean():.2f} | "
            f"{100 * ours['error'].mean():.3f} | {100 * ours['error'].max():.3f} | "
            f"{paper['fit_s'].median():.3f} | {ours['fit_s'].median():.3f} | {ratio:.1f} | "
            f"{paper['negatives_accepted'].mean():.0f} / {ours['negatives_accepted'].mean():.1f} |"
        )
    return "\n".join(lines)


def summary(df: pd.DataFrame) -> pd.DataFrame:
    """Mean error over all cases per (noise, mode, method), and the slowest fit."""
    grouped = df.groupby(["noise", "mode", "method"], sort=False)
    return grouped.agg(
        mean_error_pct=("error", lambda e: 100 * e.mean()),
        max_error_pct=("error", lambda e: 100 * e.max()),
        median_fit_s=("fit_s", "median"),
        max_fit_s=("fit_s", "max"),
        runs=("error", "size"),
    ).reset_index()


def summary_markdown(table: pd.DataFrame) -> str:
    """The summary as a markdown table (no tabulate dependency)."""
    lines = [
        "| labels | mode | method | runs | mean error % | max error % | median fit s | max fit s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in table.itertuples(index=False):
        lines.append(
            f"| {row.noise} | {row.mode} | {row.method} | {row.runs} | "
            f"{row.mean_error_pct:.3f} | {row.max_error_pct:.3f} | {row.median_fit_s:.3f} | "
            f"{row.max_fit_s:.2f} |"
        )
    return "\n".join(lines)


def case_study(config_path: Path, labels_path: Path, plan: bool = False) -> dict:
    """Learn the case study's model from its labels with and without negatives; print what changes."""
    config = load_config(config_path)
    labels = read_parquet(labels_path)
    out = {}
    for use in (False, True):
        settings = config.model_copy(
            update={"learning": config.learning.model_copy(update={"use_negatives": use})}
        )
        model, report = learn_from_labels(labels, settings)
        name = "negatives" if use else "paper"
        out[name] = {
            "training_error": report["training_error"],
            "negatives_accepted": report["negatives_accepted"],
            "fit_seconds": report["fit_seconds"],
            "false_accepts": {t["task"]: t["false_accepts"] for t in report["tasks"]},
        }
        print(
            f"\n## {name}: training error {report['training_error']:.3f}, "
            f"{report['negatives_accepted']} of {report['n_negatives']} invalid teams accepted, "
            f"fit {report['fit_seconds']:.2f} s"
        )
        print(pd.DataFrame(model.A, model.capabilities, model.agent_types).round(3).to_string())
        print(pd.DataFrame(model.b, model.capabilities, model.tasks).round(3).to_string())
        if plan:
            out[name]["plan"] = _plan(settings, model)
    return out


def _plan(config: ExperimentConfig, model: CapabilityModel) -> dict[str, Any]:
    """Solve the config's allocation with `model`; print and return teams per task and objective."""
    problem, _ = build_problem(config, model)
    result = solve_allocation(problem)
    teams, _ = plan_tables(result, problem, config)
    table = teams.pivot_table(index="task", columns="agent_type", values="count", fill_value=0)
    print(f"plan (objective {result.objective:.1f}):\n{table.to_string()}")
    return {"objective": float(result.objective), "teams": table.to_dict()}


def run_bench(cases: list[int], seeds: int, noise_seeds: int, out: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Both methods on the synthetic cases; writes results.parquet and summary.json under `out`.

    For every case and seed the ground truth is drawn as `capreq evaluate` draws it; the paper's LP
    and the learner with negatives train on the entire space and on 200 random teams per task, and
    are tested on the entire space against the clean truth. The first `noise_seeds` seeds also train
    on noisy labels ("bad-luck 2%": valid labels flipped to invalid; "symmetric 2%": either way).
    Prints one line per finished case and seed.

    Parameters
    ----------
    cases : list of int
        Synthetic cases 0-7.
    seeds : int
        Seeds per case.
    noise_seeds : int
        Of those, how many also train on noisy labels.
    out : Path
        The folder for results.parquet and summary.json (created).

    Returns
    -------
    results : DataFrame
        One row per case, seed, mode, noise and method: error, false positives and negatives, fit
        seconds, negatives accepted, ...
    summary : DataFrame
        Mean and largest error, median and largest fit time per noise, mode and method.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     results, table = run_bench([0], seeds=1, noise_seeds=0, out=Path(tmp))
    ...     written = sorted(path.name for path in Path(tmp).iterdir())
    case 0 seed 0 done
    >>> written, len(results)
    (['results.parquet', 'summary.json'], 4)
    >>> table[["mode", "method", "runs"]].values.tolist()
    [['entire', 'paper', 1], ['entire', 'negatives', 1], ['random', 'paper', 1], ['random', 'negatives', 1]]
    """
    started = time.perf_counter()
    df = run(cases, seeds, noise_seeds)
    table = summary(df)
    write_parquet(df, out / "results.parquet")
    summary_record = {
        "summary": table.to_dict(orient="records"),
        "seconds": time.perf_counter() - started,
        "note": "fit times on a shared 2-core machine; compare ratios",
    }
    write_result(summary_record, out / "summary.json")
    return df, table


def run_case_study_bench(config_path: Path, labels_path: Path, plan: bool, out: Path) -> dict:
    """Both methods on a case study's labels (and, with `plan`, their plans); writes case_study.json."""
    result = case_study(config_path, labels_path, plan)
    write_result(result, out / "case_study.json")
    return result
