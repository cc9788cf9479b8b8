"""The learn stage's report (learn_report.json): per capability its LP, per task its errors, the settings."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from capreq.config import ExperimentConfig
from capreq.learn._stage_inputs import masks_from_config
from capreq.model import CapabilityModel


def learn_report(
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
            "objective": finite_or_none(learner.objective_[c]),
            "lp_rows": int(rows[c]) if c < len(rows) else None,
        }
        for c, name in enumerate(model.capabilities)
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
        "features": learning.features,
        "infer_pattern": learning.infer_pattern,
        "n_capabilities": learning.n_capabilities,
        "capability_selection": learner.info_.get("pattern", {}).get("selection"),
        "pattern": _patterns(model, config),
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


def finite_or_none(value: float) -> float | None:
    """A float for JSON; None for NaN/inf (an LP that was not solved or is unbounded)."""
    value = float(value)
    return value if math.isfinite(value) else None


def _patterns(model: CapabilityModel, config: ExperimentConfig) -> dict[str, Any]:
    """The given masks and the learned model's own patterns (A > 0, b > 0), by name."""
    given_a, given_b = masks_from_config(config)
    types, tasks = list(model.agent_types), list(model.tasks)

    def named(cap_mask: np.ndarray, req_mask: np.ndarray, caps: list[str]) -> dict[str, Any]:
        return {
            "capability_mask": {
                c: [types[k] for k in np.flatnonzero(row)] for c, row in zip(caps, cap_mask, strict=True)
            },
            "requirement_mask": {
                t: [caps[c] for c in np.flatnonzero(req_mask[:, i])] for i, t in enumerate(tasks)
            },
        }

    learned = named(model.tol < model.A, model.b > model.tol, list(model.capabilities))
    return {"given": named(given_a, given_b, list(config.learning.capabilities)), "learned": learned}
