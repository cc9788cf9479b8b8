"""`capreq bench levels`: level features against the cumulative model, on shaped and cumulative truths.

Three parts, each with 200 random teams per task for training and the entire configuration space
for the error, both learners with negatives (``use_negatives=True``):

- **shaped**: truths with diminishing returns and "one is enough" capabilities
  (`capreq.experiment.make_shaped_truth`, default parameters), cases 0, 1 and 3, seeds 0-5 (0-3
  were looked at while the level fit and its centring were developed, 4 and 5 were not);
  the level model's error next to the cumulative model's on the same data;
- **cumulative**: the paper's truths (`capreq.experiment.case_data`), cases 0-7, seeds 0 and 1
  (seed 1 not looked at in development): the level model must err no more than the counts model +
  0.1 point.

Each level fit is also scored after `capreq.learn._levels.centre_levels` (`centred_error`, and the
training teams it labels otherwise, `centred_training_errors`, 0 by construction).
- **case study** (when an experiment folder with labels and a plan is given): the learn stage with
  ``learning.features: levels`` on the same labels, its training error next to the stored model's,
  and `check_plan` of the stored plan under the level model.

Errors, labels and plan checks do not depend on the machine's load; the fit times do.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from capreq.allocate import build_problem, check_plan, load_plan
from capreq.artifacts import artifact_path
from capreq.bench._record import write_result
from capreq.config import ExperimentConfig, load_config
from capreq.experiment import case_data, make_shaped_truth
from capreq.io import read_parquet
from capreq.learn import CapabilityLearner, learn_from_labels
from capreq.learn._levels import centre_levels
from capreq.model import DEFAULT_TOL, level_capability, load_model

SHAPED_STREAM = 1  # the shaped truths' seeds: SeedSequence([seed, case, SHAPED_STREAM])
TARGETS = {"shaped_error": 0.01, "cumulative_excess": 0.001, "fit_s": 5.0}
TIMING_LOAD = 1.5  # above this 1-minute load (2 cores) fit times are no measurement: not recorded
FEATURES = ("counts", "levels")


def shaped_data(case: int, seed: int, per_task: int = 200) -> tuple[Any, tuple, tuple]:
    """A shaped truth, its random training teams and its entire space (all with true labels)."""
    truth_seq, subset_seq = np.random.SeedSequence([seed, case, SHAPED_STREAM]).spawn(2)
    truth = make_shaped_truth(case, np.random.default_rng(truth_seq))
    return truth, truth.random_subset(per_task, np.random.default_rng(subset_seq)), truth.dataset()


def compare(truth: Any, train: tuple, test: tuple) -> dict[str, Any]:
    """Both learners (with negatives) on one instance: error on `test`, fit seconds, negatives accepted."""
    row: dict[str, Any] = {}
    for features in FEATURES:
        learner = CapabilityLearner(
            truth.capability_mask, truth.requirement_mask, use_negatives=True, features=features, centre=False
        ).fit(*train)
        row[f"{features}_error"] = float(np.mean(learner.predict(test[0], test[1]) != test[2]))
        row[f"{features}_fit_s"] = float(learner.fit_seconds_)
        row[f"{features}_negatives_accepted"] = int(learner.negatives_accepted_)
        if features == "levels":
            levels, b = centre_levels(
                learner.levels_, learner.requirements_, *train, level_penalty=learner.level_penalty
            )
            row["centred_error"] = float(np.mean(_predict(levels, b, *test[:2]) != test[2]))
            row["centred_training_errors"] = int(np.sum(_predict(levels, b, *train[:2]) != train[2]))
    return row


def _predict(levels: np.ndarray, b: np.ndarray, teams: np.ndarray, tasks: np.ndarray) -> np.ndarray:
    """Valid iff every capability's level total reaches its threshold (the learner's own rule)."""
    return np.all(level_capability(levels, teams) >= b[:, tasks].T - DEFAULT_TOL, axis=1)


def case_study(config_path: Path, exp_dir: Path) -> dict[str, Any]:
    """The learn stage with levels on an experiment's labels, and its stored plan checked under it."""
    config: ExperimentConfig = load_config(config_path)
    labels = read_parquet(artifact_path(exp_dir, "labels"))
    stored = load_model(exp_dir)
    counts_error = float(
        np.mean(stored.predict(_teams(labels, config), list(labels["task"])) != labels["valid"])
    )
    levels_config = config.model_copy(
        update={"learning": config.learning.model_copy(update={"features": "levels", "bootstrap": 0})}
    )
    model, report = learn_from_labels(labels, levels_config)
    out: dict[str, Any] = {
        "n_labels": len(labels),
        "counts_training_error": counts_error,
        "levels_training_error": float(report["training_error"]),
        "levels_negatives_accepted": int(report["negatives_accepted"]),
        "largest_level_spread": float(np.ptp(model.levels, axis=2).max())
        if model.levels is not None
        else 0.0,
    }
    if config.allocation is not None and artifact_path(exp_dir, "allocation_report").exists():
        _, _, result = load_plan(config, exp_dir)
        problem, _ = build_problem(config, model)
        out["plan_issues_under_levels"] = check_plan(problem, result)
    return out


def _teams(labels: Any, config: ExperimentConfig) -> np.ndarray:
    """The labels table's count columns in the config's agent-type order."""
    return labels[config.agent_type_names].to_numpy()


def run_bench(
    shaped_cases: tuple[int, ...] = (0, 1, 3),
    shaped_seeds: tuple[int, ...] = tuple(range(6)),
    cumulative_cases: tuple[int, ...] = tuple(range(8)),
    cumulative_seeds: tuple[int, ...] = (0, 1),
    experiment: tuple[Path, Path] | None = None,
    out: Path | None = None,
) -> dict[str, Any]:
    """Run the three parts; write JSON to `out` when given. Returns the result."""
    shaped = [
        {"case": case, "seed": seed, **compare(*shaped_data(case, seed))}
        for case in shaped_cases
        for seed in shaped_seeds
    ]
    cumulative = []
    for case in cumulative_cases:
        for seed in cumulative_seeds:
            truth, trains = case_data(case=case, seed=seed)
            cumulative.append(
                {"case": case, "seed": seed, **compare(truth, trains["random"], trains["entire"])}
            )
    load = list(os.getloadavg())
    timed = load[0] < TIMING_LOAD
    result: dict[str, Any] = {
        "shaped": shaped,
        "cumulative": cumulative,
        "targets": TARGETS,
        "load": load,
        "fit_times_recorded": timed,
    }
    if experiment is not None:
        result["case_study"] = case_study(*experiment)
    result["passed"] = _passed(result)
    if not timed:  # errors hold at any load, fit times do not: keep them out of the record
        for row in (*shaped, *cumulative):
            for features in FEATURES:
                row[f"{features}_fit_s"] = None
    if out is not None:
        write_result(result, out)
    return result


def _passed(result: dict[str, Any]) -> dict[str, bool | None]:
    """Which targets hold (fit times only mean something at low load)."""
    passed: dict[str, bool | None] = {}
    for model, key in (("levels", ""), ("centred", "_centred")):
        passed[f"shaped_error{key}"] = all(
            r[f"{model}_error"] <= TARGETS["shaped_error"] for r in result["shaped"]
        )
        passed[f"cumulative_excess{key}"] = all(
            r[f"{model}_error"] <= r["counts_error"] + TARGETS["cumulative_excess"] + 1e-12
            for r in result["cumulative"]
        )
    fits = [r["levels_fit_s"] for part in ("shaped", "cumulative") for r in result[part]]
    passed |= {
        "fit_s": max(fits) < TARGETS["fit_s"] if result["fit_times_recorded"] else None,
    }
    study = result.get("case_study")
    if study is not None:
        passed["case_study"] = study["levels_training_error"] <= study[
            "counts_training_error"
        ] and not study.get("plan_issues_under_levels")
    return passed


def format_table(result: dict[str, Any]) -> str:
    """The bench as Markdown tables (errors in %, median fit seconds)."""
    lines = [
        "| truth | case | seed | counts error | levels error | centred | counts fit s | levels fit s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for part in ("shaped", "cumulative"):
        for r in result[part]:
            times = " | ".join(_seconds(r[f"{features}_fit_s"]) for features in FEATURES)
            lines.append(
                f"| {part} | {r['case']} | {r['seed']} | {100 * r['counts_error']:.2f}% | "
                f"{100 * r['levels_error']:.2f}% | {100 * r['centred_error']:.2f}% | {times} |"
            )
    study = result.get("case_study")
    if study is not None:
        counts, levels = (100 * study[f"{f}_training_error"] for f in FEATURES)
        lines += [
            "",
            f"case study: {study['n_labels']} labels, training error counts {counts:.2f}% levels "
            f"{levels:.2f}%, largest level spread {study['largest_level_spread']:.3g}, "
            f"plan issues under levels: {study.get('plan_issues_under_levels')}",
        ]
    lines += ["", f"targets passed: {result['passed']} (load {result['load'][0]:.2f})"]
    return "\n".join(lines)


def _seconds(value: float | None) -> str:
    """A fit time, or "-" when the load kept it out of the record."""
    return "-" if value is None else f"{value:.2f}"


def main(argv: list[str] | None = None) -> None:
    """`python -m capreq.bench.levels [OUT] [CONFIG EXPERIMENT_DIR]`: run, print, write."""
    import sys

    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else Path("data/bench/levels.json")
    experiment = (Path(args[1]), Path(args[2])) if len(args) >= 3 else None
    print(format_table(run_bench(experiment=experiment, out=out)))


if __name__ == "__main__":
    main()
