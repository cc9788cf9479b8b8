"""The paper's case study without Prefect: sample -> simulate -> label -> learn, plus its story checks."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from capreq.config import ExperimentConfig
from capreq.io import write_bytes_atomic, write_json, write_parquet
from capreq.learn import learn_from_labels
from capreq.model import CapabilityModel
from capreq.pipeline import artifact_path
from capreq.sim import Progress, can_lift, run_sweep
from capreq.trials import label_table, label_trials, sample_teams


@dataclass
class CaseStudy:
    """Everything one case-study run produced (also written under the experiment folder)."""

    teams: pd.DataFrame
    trials: pd.DataFrame
    labels: pd.DataFrame
    model: CapabilityModel
    report: dict[str, Any]
    label_table: pd.DataFrame
    story: dict[str, bool] = field(default_factory=dict)


def sample_and_simulate(
    config: ExperimentConfig,
    out_dir: Path | None = None,
    workers: int | None = None,
    progress: Progress | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The sample and simulate stages: teams.parquet and trials.parquet (+ trials.d/, traces/)."""
    out_dir = Path(out_dir) if out_dir is not None else config.experiment_dir()
    teams = sample_teams(config, np.random.default_rng(config.seed))
    write_parquet(teams, out_dir / "teams.parquet")
    trials = run_sweep(config, teams, out_dir, workers=workers, progress=progress)
    write_parquet(trials, out_dir / "trials.parquet")
    return teams, trials


def run_case_study(
    config: ExperimentConfig,
    out_dir: Path | None = None,
    workers: int | None = None,
    progress: Progress | None = None,
) -> CaseStudy:
    """Sample, simulate, label and learn; write every stage's artifact; check the paper's story."""
    out_dir = Path(out_dir) if out_dir is not None else config.experiment_dir()
    teams, trials = sample_and_simulate(config, out_dir, workers, progress)
    labels = label_trials(trials, config)
    write_parquet(labels, out_dir / "labels.parquet")
    model, report = learn_from_labels(labels, config)
    table = label_table(trials, labels, config, model)
    write_parquet(model.capability_table(), out_dir / "capabilities.parquet")
    write_parquet(model.requirement_table(), out_dir / "requirements.parquet")
    model.to_json(out_dir / "model.json")
    write_json(report, out_dir / "learn_report.json")
    write_parquet(table, out_dir / "label_table.parquet")
    return CaseStudy(teams, trials, labels, model, report, table, story_checks(model, config))


def story_checks(
    model: CapabilityModel, config: ExperimentConfig, perception: str = "P", light: str = "ML"
) -> dict[str, bool]:
    """The paper's qualitative findings, stated in terms of the agent types' physics (not their names).

    - perception: every type with the longest perception range learns more `perception` than every
      type with the shortest range (paper: smallbot 2 and largebot 3 over smallbot 1 and largebot 1);
    - light: among the types that lift light blocks, the fastest light picker learns more `light`
      manipulation than the slowest (paper: largebot 2 over largebot 3).
    """
    out: dict[str, bool] = {}
    types = list(model.agent_types)
    by_name = {a.name: a for a in config.agent_types}
    if perception in model.capabilities:
        row = model.A[model.capabilities.index(perception)]
        ranges = np.array([by_name[t].perception_range_m for t in types])
        far, near = row[ranges == ranges.max()], row[ranges == ranges.min()]
        out["perception"] = bool(ranges.max() > ranges.min() and far.min() > near.max())
    if light in model.capabilities:
        row = model.A[model.capabilities.index(light)]
        lifters = [k for k, t in enumerate(types) if can_lift(by_name[t], "light")]
        times = [by_name[types[k]].pick_time_s.get("light", np.inf) for k in lifters]
        if len(lifters) >= 2 and min(times) < max(times):
            fast, slow = lifters[int(np.argmin(times))], lifters[int(np.argmax(times))]
            out["light"] = bool(row[fast] > row[slow])
    return out


def matrix_tables(model: CapabilityModel) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(A^T: agent types x capabilities, b^T: tasks x capabilities), like the paper's Tables IV-V."""
    a_table = pd.DataFrame(model.A.T, index=list(model.agent_types), columns=list(model.capabilities))
    b_table = pd.DataFrame(model.b.T, index=list(model.tasks), columns=list(model.capabilities))
    return a_table, b_table


def label_and_learn(
    trials: pd.DataFrame, config: ExperimentConfig, exp_dir: str | Path
) -> tuple[pd.DataFrame, CapabilityModel, dict[str, Any], pd.DataFrame]:
    """The label and learn stages without Prefect: write their artifacts under exp_dir (atomically)
    and return (labels, model, report, label_table)."""
    labels = label_trials(trials, config)
    write_parquet(labels, artifact_path(exp_dir, "labels"))
    model, report = learn_from_labels(labels, config)
    table = label_table(trials, labels, config, model)
    write_parquet(model.capability_table(), artifact_path(exp_dir, "capabilities"))
    write_parquet(model.requirement_table(), artifact_path(exp_dir, "requirements"))
    write_bytes_atomic(artifact_path(exp_dir, "model"), model.to_json().encode())
    write_json(report, artifact_path(exp_dir, "learn_report"))
    write_parquet(table, artifact_path(exp_dir, "label_table"))
    return labels, model, report, table
