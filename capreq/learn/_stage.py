"""The learn stage: sparsity masks from the config, then CapabilityLearner on the validity labels."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from capreq.config import ExperimentConfig
from capreq.errors import ConfigError, DataError
from capreq.learn._learner import CapabilityLearner
from capreq.model import CapabilityModel


def masks_from_config(config: ExperimentConfig) -> tuple[np.ndarray, np.ndarray]:
    """(capability_mask (C, K), requirement_mask (C, M)) bool from learning.capability_mask /
    requirement_mask. A capability missing from capability_mask may be held by every agent type, a
    task missing from requirement_mask may require every capability (no prior); an empty list means
    none."""
    learning = config.learning
    types, tasks, caps = config.agent_type_names, config.task_names, learning.capabilities
    type_index = {name: k for k, name in enumerate(types)}
    cap_index = {name: c for c, name in enumerate(caps)}
    capability_mask = np.zeros((len(caps), len(types)), dtype=bool)
    for c, cap in enumerate(caps):
        holders = learning.capability_mask.get(cap, types)
        for name in holders:
            if name not in type_index:
                raise ConfigError(f"learning.capability_mask[{cap}]: unknown agent type {name!r}")
            capability_mask[c, type_index[name]] = True
        if not capability_mask[c].any():
            raise ConfigError(
                f"learning.capability_mask[{cap}]: no agent type holds capability "
                f"{cap!r}; its LP would be infeasible (sum_k a_ck = 1)"
            )
    requirement_mask = np.zeros((len(caps), len(tasks)), dtype=bool)
    for m, task in enumerate(tasks):
        for cap in learning.requirement_mask.get(task, caps):
            if cap not in cap_index:
                raise ConfigError(f"learning.requirement_mask[{task}]: unknown capability {cap!r}")
            requirement_mask[cap_index[cap], m] = True
    return capability_mask, requirement_mask


def labelled_samples(
    labels: pd.DataFrame, config: ExperimentConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(teams (n, K) int, task indices (n,), valid (n,) bool) from a labels table."""
    types = config.agent_type_names
    missing = [c for c in ("task", "valid", *types) if c not in labels.columns]
    if missing:
        raise DataError(f"labels table: missing column(s) {missing}")
    order = {name: m for m, name in enumerate(config.task_names)}
    unknown = sorted(set(labels["task"].astype(str)) - set(order))
    if unknown:
        raise DataError(f"labels table: unknown task(s) {unknown}; the config defines {config.task_names}")
    if labels.empty:
        raise DataError("labels table: no labelled teams to learn from")
    teams = labels[types].to_numpy()
    if not np.issubdtype(teams.dtype, np.number) or np.any(teams < 0) or np.any(teams != np.round(teams)):
        raise DataError(f"labels table: count columns {types} must hold non-negative integers")
    tasks = labels["task"].astype(str).map(order).to_numpy(dtype=np.int64)
    valid = labels["valid"].to_numpy()
    if valid.dtype != bool:
        if not np.all(np.isin(valid, (0, 1))):
            raise DataError("labels table: column valid must be boolean")
        valid = valid.astype(bool)
    return teams.astype(np.int64), tasks, valid


def learn_from_labels(
    labels: pd.DataFrame, config: ExperimentConfig
) -> tuple[CapabilityModel, dict[str, Any]]:
    """Fit A and b to the labels with the config's learner settings; (model, JSON-ready report)."""
    capability_mask, requirement_mask = masks_from_config(config)
    teams, tasks, valid = labelled_samples(labels, config)
    _check_positives(tasks, valid, requirement_mask, config)
    learning = config.learning
    learner = CapabilityLearner(
        capability_mask,
        requirement_mask,
        alpha_b=learning.alpha_b,
        alpha_a=learning.alpha_a,
        backend=learning.backend,
        use_negatives=learning.use_negatives,
        negative_options=learning.negative_options or None,
    )
    learner.fit(teams, tasks, valid)
    model = learner.to_model(config.agent_type_names, learning.capabilities, config.task_names)
    report = _report(learner, model, teams, tasks, valid, config)
    return model, report


def _check_positives(
    tasks: np.ndarray, valid: np.ndarray, requirement_mask: np.ndarray, config: ExperimentConfig
) -> None:
    """A task that requires capabilities needs a valid team, or its requirement b is unbounded."""
    for m, task in enumerate(config.task_names):
        mine = tasks == m
        if requirement_mask[:, m].any() and not valid[mine].any():
            caps = [
                c for c, on in zip(config.learning.capabilities, requirement_mask[:, m], strict=True) if on
            ]
            raise DataError(
                f"task {task!r}: none of its {int(mine.sum())} labelled teams is valid (rule "
                f"{config.labeling.rule}, P >= {config.labeling.min_probability}), so its "
                f"requirements {caps} are unbounded; sample more/larger teams, run more trials, raise "
                f"tasks[{m}].threshold_s, or set learning.requirement_mask[{task}] to []"
            )


def _report(
    learner: Any,
    model: CapabilityModel,
    teams: np.ndarray,
    tasks: np.ndarray,
    valid: np.ndarray,
    config: ExperimentConfig,
) -> dict[str, Any]:
    """Per-capability status/objective, per-task training error, negatives accepted, settings."""
    predicted = model.predict(teams, tasks)
    info = getattr(learner, "info_", {})
    rows = info.get("rows", [])
    capabilities = [
        {
            "capability": name,
            "status": str(learner.status_[c]),
            "objective": _finite(learner.objective_[c]),
            "lp_rows": int(rows[c]) if c < len(rows) else None,
        }
        for c, name in enumerate(config.learning.capabilities)
    ]
    per_task = []
    for m, task in enumerate(config.task_names):
        mine = tasks == m
        errors = int(np.sum(predicted[mine] != valid[mine]))
        per_task.append(
            {
                "task": task,
                "n_teams": int(mine.sum()),
                "n_valid": int(valid[mine].sum()),
                "n_errors": errors,
                "error": errors / int(mine.sum()) if mine.any() else None,
                "false_accepts": int(np.sum(predicted[mine] & ~valid[mine])),
                "false_rejects": int(np.sum(~predicted[mine] & valid[mine])),
            }
        )
    learning = config.learning
    return {
        "backend": learning.backend,
        "use_negatives": learning.use_negatives,
        "alpha_b": learning.alpha_b,
        "alpha_a": learning.alpha_a,
        "fit_seconds": float(learner.fit_seconds_),
        "n_labels": len(valid),
        "n_valid": int(valid.sum()),
        "n_negatives": int((~valid).sum()),
        "negatives_accepted": int(learner.negatives_accepted_),
        "training_error": float(np.mean(predicted != valid)),
        "capabilities": capabilities,
        "tasks": per_task,
        "labeling": {
            "rule": config.labeling.rule,
            "min_probability": config.labeling.min_probability,
            "confidence": config.labeling.confidence,
        },
    }


def _finite(value: float) -> float | None:
    """A float for JSON; None for NaN/inf (an LP that was not solved or is unbounded)."""
    value = float(value)
    return value if math.isfinite(value) else None
