"""A plan under the config's team policy: the labels and the bootstrap refits it needs, then the solve."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from capreq.allocate import (
    AllocationProblem,
    AllocationResult,
    TeamPolicy,
    apply_team_policy,
    build_problem,
    policy_report,
    scenario_config,
    solve_allocation,
    team_policy,
)
from capreq.config import ExperimentConfig
from capreq.errors import DataError
from capreq.io import read_json, read_parquet
from capreq.learn import bootstrap_samples
from capreq.model import CapabilityModel
from capreq.pipeline import artifact_path


def plan_with_policy(
    config: ExperimentConfig,
    model: CapabilityModel,
    *,
    labels: pd.DataFrame | None = None,
    bootstrap: dict[str, Any] | None = None,
    time_limit_s: float | None = None,
) -> tuple[AllocationProblem, AllocationResult, dict[str, Any]]:
    """Plan with ``allocation.teams`` (nominal, evidence or robust) and report each team's evidence.

    Parameters
    ----------
    config : ExperimentConfig
        A config with an `allocation:` section.
    model : CapabilityModel
        The learned A and b.
    labels : DataFrame, optional
        The labels table (needed by ``evidence``; gives every policy's trialled witnesses).
    bootstrap : dict, optional
        bootstrap.json's contents (needed by ``robust``; gives every policy's pi).
    time_limit_s : float, optional
        Overrides ``allocation.time_limit_s``.

    Returns
    -------
    problem : AllocationProblem
        With the policy's team filter.
    result : AllocationResult
        The plan (its ``info.team_policy`` is the report too).
    report : dict
        `capreq.allocate.policy_report`: the policy, whether it held, per task its team's evidence.

    Raises
    ------
    PolicyInfeasibleError
        When no team meets the policy for some task (the message names it).
    DataError
        When the policy needs labels or refits that were not given.
    """
    scen = scenario_config(config)
    policy = config_policy(config, labels, bootstrap)
    problem, _ = build_problem(config, model)
    problem = apply_team_policy(problem, policy)
    result = solve_allocation(
        problem,
        solver=scen.solver,
        time_limit_s=scen.time_limit_s if time_limit_s is None else time_limit_s,
        formulation=scen.formulation,
        seed=config.seed,
    )
    report = policy_report(problem, result, policy)
    result.info.team_policy = report
    return problem, result, report


def config_policy(
    config: ExperimentConfig, labels: pd.DataFrame | None, bootstrap: dict[str, Any] | None
) -> TeamPolicy:
    """The TeamPolicy of ``allocation.teams`` / ``robust_level`` with the labels and refits given.

    Raises
    ------
    DataError
        When the policy needs labels or refits that are None (the message says which and why).
    """
    scen = scenario_config(config)
    samples = bootstrap_samples(bootstrap) if bootstrap and bootstrap.get("n_boot") else None
    return team_policy(
        scen.teams,
        config.agent_type_names,
        config.task_names,
        robust_level=scen.robust_level,
        labels=labels,
        samples=samples,
    )


def policy_inputs(
    config: ExperimentConfig, exp_dir: str | Path | None = None
) -> tuple[pd.DataFrame | None, dict[str, Any] | None]:
    """The labels and the bootstrap refits of an experiment dir (None when absent)."""
    exp_dir = Path(exp_dir) if exp_dir is not None else config.experiment_dir()
    labels_path, boot_path = artifact_path(exp_dir, "labels"), artifact_path(exp_dir, "bootstrap")
    labels = read_parquet(labels_path) if labels_path.exists() else None
    bootstrap = read_json(boot_path) if boot_path.exists() else None
    return labels, bootstrap


def experiment_inputs(
    config: ExperimentConfig, exp_dir: str | Path | None = None
) -> tuple[CapabilityModel, pd.DataFrame | None, dict[str, Any] | None]:
    """The learned model, the labels and the bootstrap refits of an experiment dir (None when absent).

    Raises
    ------
    DataError
        When model.json is missing (the message names the file and the command that writes it).
    """
    exp_dir = Path(exp_dir) if exp_dir is not None else config.experiment_dir()
    model_path = artifact_path(exp_dir, "model")
    if not model_path.exists():
        raise DataError(f"{model_path}: no learned model; run `capreq run CONFIG` first")
    return (CapabilityModel.from_json(model_path), *policy_inputs(config, exp_dir))
