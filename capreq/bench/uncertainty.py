"""How sure is the model, measured: bootstrap speed, pi calibration on synthetic cases, plan reliability.

Three parts, each printed as a table and written to one JSON under data/bench/:

- ``refits``: the case study's bootstrap, serially and on a process pool, in the same run;
- ``calibration``: synthetic cases, teams with pi(y) >= 0.95 against the truth, beside the nominal
  model's own precision (the baseline);
- ``policies``: the case-study plan under each team policy, executed under many seeds: the share of
  runs meeting every threshold, per task rates and the cost premium over the nominal plan.
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from capreq.allocate import PolicyInfeasibleError
from capreq.artifacts import artifact_path
from capreq.bench._record import write_result
from capreq.config import ExperimentConfig, apply_overrides
from capreq.experiment import (
    case_data,
    execute_seeds,
    execution_seeds,
    experiment_inputs,
    plan_with_policy,
)
from capreq.io import write_json
from capreq.learn import CapabilityLearner, ModelBootstrap, bootstrap_from_labels

Progress = Callable[[str], None]


def bench_refits(config: ExperimentConfig, labels: pd.DataFrame, n_boot: int, workers: int) -> dict[str, Any]:
    """Seconds of `n_boot` refits of the case study serially and on `workers` processes (same run)."""
    cfg = config.model_copy(update={"learning": config.learning.model_copy(update={"bootstrap": n_boot})})
    rows = []
    for w in sorted({1, workers}):
        started = time.perf_counter()
        report = bootstrap_from_labels(labels, cfg, workers=w)
        rows.append({"workers": w, "n_boot": n_boot, "seconds": time.perf_counter() - started})
    base = rows[0]["seconds"]
    for row in rows:
        row["speedup"] = base / row["seconds"]
    return {"rows": rows, "report": report}


def bench_calibration(
    cases: Sequence[int], n_boot: int, per_task: int, workers: int, seed: int = 0, level: float = 0.95
) -> pd.DataFrame:
    """Per synthetic case: teams with pi >= level and how many are truly valid, beside the nominal model.

    Trained on `per_task` random teams per task with their true labels (team-level bootstrap only:
    the synthetic labels have no trials); pi is evaluated on every team of every task's space.
    """
    rows = []
    for case in cases:
        truth, trains = case_data(case, seed, per_task=per_task)
        teams, tasks, valid = trains["random"]
        masks = (truth.capability_mask, truth.requirement_mask)
        boot = ModelBootstrap(*masks, n_boot=n_boot, workers=workers, random_state=seed).fit(
            teams, tasks, valid
        )
        nominal = CapabilityLearner(*masks, on_degenerate="report").fit(teams, tasks, valid)
        all_teams, all_tasks, truly = trains["entire"]
        pi = boot.acceptance(all_teams, all_tasks)
        sure = pi >= level - 1e-12
        predicted = nominal.predict(all_teams, all_tasks)
        rows.append(
            {
                "case": case,
                "teams": len(all_teams),
                "truly_valid": int(truly.sum()),
                "sure": int(sure.sum()),
                "sure_valid": int((sure & truly).sum()),
                "sure_precision": float((sure & truly).sum() / max(1, sure.sum())),
                "nominal_accepted": int(predicted.sum()),
                "nominal_precision": float((predicted & truly).sum() / max(1, predicted.sum())),
                "sure_recall": float((sure & truly).sum() / max(1, truly.sum())),
                "seconds": float(boot.fit_seconds_),
            }
        )
    table = pd.DataFrame(rows)
    total = {
        "case": "all",
        "teams": int(table["teams"].sum()),
        "truly_valid": int(table["truly_valid"].sum()),
        "sure": int(table["sure"].sum()),
        "sure_valid": int(table["sure_valid"].sum()),
        "sure_precision": float(table["sure_valid"].sum() / max(1, table["sure"].sum())),
        "nominal_accepted": int(table["nominal_accepted"].sum()),
        "nominal_precision": float(
            (table["nominal_precision"] * table["nominal_accepted"]).sum()
            / max(1, table["nominal_accepted"].sum())
        ),
        "sure_recall": float(table["sure_valid"].sum() / max(1, table["truly_valid"].sum())),
        "seconds": float(table["seconds"].sum()),
    }
    return pd.concat([table, pd.DataFrame([total])], ignore_index=True)


def bench_policies(
    config: ExperimentConfig,
    policies: Sequence[str],
    n_seeds: int,
    workers: int,
    robust_level: float = 0.05,
    progress: Progress | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Each policy's plan executed under `n_seeds` seeds: (summary per policy, per-task rates)."""
    model, labels, bootstrap = experiment_inputs(config)
    summary: list[dict[str, Any]] = []
    rates_all = []
    nominal_cost = None
    for name in policies:
        cfg = apply_overrides(config, {"allocation.teams": name, "allocation.robust_level": robust_level})
        started = time.perf_counter()
        try:
            problem, result, report = plan_with_policy(cfg, model, labels=labels, bootstrap=bootstrap)
        except PolicyInfeasibleError as exc:
            summary.append({"policy": name, "infeasible": str(exc)})
            continue
        solve_s = time.perf_counter() - started
        started = time.perf_counter()
        _runs, rates = execute_seeds(cfg, problem, result, execution_seeds(cfg, n_seeds), workers=workers)
        exec_s = time.perf_counter() - started
        nominal_cost = result.objective if name == "nominal" else nominal_cost
        total = rates.iloc[-1]
        summary.append(
            {
                "policy": name,
                "held": report["held"],
                "objective": result.objective,
                "premium": (result.objective / nominal_cost - 1.0) if nominal_cost else float("nan"),
                "makespan_s": result.makespan,
                "agents": len(result.routes),
                "all_met": int(total["met"]),
                "runs": int(total["runs"]),
                "share": float(total["rate"]),
                "low": float(total["low"]),
                "high": float(total["high"]),
                "teams": "; ".join(f"{r['task']} {r['team_id']}" for r in report["teams"]),
                "solve_s": solve_s,
                "execute_s": exec_s,
            }
        )
        rates_all.append(rates.assign(policy=name))
        if progress:
            progress(f"{name}: all thresholds met in {int(total['met'])} of {int(total['runs'])} runs")
    return pd.DataFrame(summary), pd.concat(rates_all, ignore_index=True) if rates_all else pd.DataFrame()


def run_bench(
    config: ExperimentConfig,
    *,
    n_boot: int = 200,
    cases: Sequence[int] = tuple(range(8)),
    case_boot: int = 100,
    per_task: int = 50,
    n_seeds: int = 50,
    workers: int = 2,
    out: str | Path = "data/bench/uncertainty.json",
    progress: Progress | None = None,
) -> dict[str, Any]:
    """All three parts; writes the case study's bootstrap.json (used by the policies) and `out`."""
    from capreq.io import read_parquet

    say = progress or (lambda _: None)
    exp_dir = config.experiment_dir()
    labels = read_parquet(artifact_path(exp_dir, "labels"))  # the label stage's artifact
    refits = bench_refits(config, labels, n_boot, workers)
    write_json(refits.pop("report"), artifact_path(exp_dir, "bootstrap"))  # the learn stage's
    say(pd.DataFrame(refits["rows"]).to_string(index=False))
    calibration = bench_calibration(cases, case_boot, per_task, workers)
    say(calibration.to_string(index=False))
    summary, rates = bench_policies(config, ("nominal", "evidence", "robust"), n_seeds, workers, progress=say)
    say(summary.drop(columns=["teams"], errors="ignore").to_string(index=False))
    result = {
        "refits": refits["rows"],
        "calibration": calibration.to_dict("records"),
        "policies": summary.to_dict("records"),
        "rates": rates.to_dict("records"),
        "settings": {
            "n_boot": n_boot,
            "case_boot": case_boot,
            "per_task": per_task,
            "n_seeds": n_seeds,
            "workers": workers,
            "cpus": os.cpu_count(),
            "machine": platform.platform(),
            "note": "shared machine (2 cores, other jobs running): absolute times are noisy",
        },
    }
    write_result(result, out)
    return result
