"""The learn stage: sparsity masks from the config, then CapabilityLearner on the validity labels."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from capreq.config import ExperimentConfig
from capreq.errors import ConfigError, DataError
from capreq.learn._bootstrap import ModelBootstrap, bootstrap_tables
from capreq.learn._learner import CapabilityLearner
from capreq.model import CapabilityModel


def masks_from_config(config: ExperimentConfig) -> tuple[np.ndarray, np.ndarray]:
    """The sparsity patterns (the paper's A1 and B1) from the config's learning section.

    A capability missing from ``learning.capability_mask`` may be held by every agent type, a task
    missing from ``learning.requirement_mask`` may require every capability (no prior); an empty
    list means none.

    Parameters
    ----------
    config : ExperimentConfig
        The experiment config.

    Returns
    -------
    capability_mask : (C, K) bool array
        Which agent types may hold each capability (rows in ``learning.capabilities`` order,
        columns in agent-type order).
    requirement_mask : (C, M) bool array
        Which capabilities each task may require (columns in task order).

    Raises
    ------
    ConfigError
        When a capability is given no agent type (its LP would be infeasible), or a mask names an
        unknown agent type or capability (which a validated config never does).

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config(
    ...     learning={
    ...         "capabilities": ["P", "ML"],
    ...         "capability_mask": {"ML": ["lifter"]},
    ...         "requirement_mask": {"look": ["P"]},
    ...     }
    ... )
    >>> capability_mask, requirement_mask = masks_from_config(config)
    >>> capability_mask.tolist()  # P: no prior, ML: lifters only
    [[True, True], [False, True]]
    >>> requirement_mask.tolist()  # look: P only, fetch: no prior
    [[True, True], [False, True]]
    """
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
    """The learner's arrays (teams, task indices, valid) from a labels table.

    Parameters
    ----------
    labels : DataFrame
        Columns task, valid and one count column per agent type (as `label_trials` writes them).
    config : ExperimentConfig
        Gives the agent-type columns and the task order.

    Returns
    -------
    teams : (n, K) int64 array
        Agents per type of each labelled team.
    tasks : (n,) int64 array
        Index of each row's task in the config's task order.
    valid : (n,) bool array
        The labels.

    Raises
    ------
    DataError
        When a column is missing, a task is unknown, the table is empty, a count is not a
        non-negative integer or `valid` is not boolean (or 0/1).

    Examples
    --------
    >>> import pandas as pd
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> labels = pd.DataFrame(
    ...     {"task": ["look", "look", "fetch"], "scout": [2, 1, 0], "lifter": [0, 0, 1],
    ...      "valid": [True, False, False]}
    ... )
    >>> teams, tasks, valid = labelled_samples(labels, config)
    >>> teams.tolist(), tasks.tolist(), valid.tolist()
    ([[2, 0], [1, 0], [0, 1]], [0, 0, 1], [True, False, False])
    """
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
    """The learn stage: fit A and b to the validity labels with the config's learner settings.

    The masks come from `masks_from_config`, the options (alpha_b, alpha_a, backend,
    use_negatives, negative_options, features, infer_pattern) from ``config.learning``;
    `CapabilityLearner` does the fit. With ``infer_pattern`` the data may give another number of
    capabilities than the config names: they are then called ``learned_0``, ``learned_1``, ...

    Parameters
    ----------
    labels : DataFrame
        The labels table (`capreq.trials.label_trials`): task, valid and one count column per
        agent type.
    config : ExperimentConfig
        The experiment config.

    Returns
    -------
    model : CapabilityModel
        The learned, named A and b (fit settings and LP statuses in ``meta``).
    report : dict
        JSON-ready summary (learn_report.json): settings, fit_seconds, label counts,
        negatives_accepted, training_error, per capability its status, objective and LP rows, per
        task its team counts and errors.

    Raises
    ------
    DataError
        When the labels table is malformed (see `labelled_samples`), or a task that requires a
        capability has no valid team (its requirement would be unbounded).
    ConfigError
        When the masks are unusable (see `masks_from_config`).

    Examples
    --------
    >>> import pandas as pd
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> labels = pd.DataFrame(
    ...     {
    ...         "task": ["look"] * 3 + ["fetch"] * 2,
    ...         "scout": [2, 0, 1, 0, 0],
    ...         "lifter": [0, 1, 0, 1, 2],
    ...         "valid": [True, True, False, False, True],
    ...     }
    ... )
    >>> model, report = learn_from_labels(labels, config)
    >>> model.predict(labels[["scout", "lifter"]].to_numpy(), list(labels["task"])).tolist()
    [True, True, False, False, True]
    >>> report["training_error"], [c["status"] for c in report["capabilities"]]
    (0.0, ['optimal', 'optimal'])
    """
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
        negative_options=learning.negative_options.options() or None,
        features=learning.features,
        infer_pattern=learning.infer_pattern,
        n_capabilities=learning.n_capabilities,
    )
    learner.fit(teams, tasks, valid)
    model = learner.to_model(
        config.agent_type_names, _capability_names(learner, learning.capabilities), config.task_names
    )
    report = _report(learner, model, teams, tasks, valid, config)
    if learning.infer_pattern:  # the model view shows the inferred pattern beside the given one
        model.meta["pattern"] = report["pattern"]
    return model, report


def bootstrap_from_labels(
    labels: pd.DataFrame, config: ExperimentConfig, *, workers: int = 1, executor: Any = None
) -> dict[str, Any]:
    """The learn stage's bootstrap (bootstrap.json): ``learning.bootstrap`` refits, two levels.

    Each refit relabels every team from its resampled trials (the labels table's n_trials,
    n_success and required_successes), resamples the teams of each task, and refits with the
    learn stage's settings (`ModelBootstrap`, seeded by ``config.seed``).

    Parameters
    ----------
    labels : DataFrame
        The labels table (`capreq.trials.label_trials`).
    config : ExperimentConfig
        The experiment config; ``learning.bootstrap`` is the number of refits (0: none).
    workers : int, default 1
        Processes for the refits when no `executor` is given.
    executor : concurrent.futures.Executor, optional
        Where to run the batches of refits.

    Returns
    -------
    dict
        JSON-ready: n_boot, level, tol, the samples ``A`` (n_boot, C, K) and ``b``
        (n_boot, C, M) (inf as None), per task the replicates that kept no valid team
        (``degenerate``), ``acceptance`` (task, team_id, pi, valid of every labelled team) and
        ``agents_alone`` (capability, task, agent_type, median, low, high of b_ci / a_ck). With
        ``learning.bootstrap: 0`` only n_boot = 0 and empty tables.

    Examples
    --------
    >>> import pandas as pd
    >>> from capreq.config import example_config
    >>> config = example_config(learning={"capabilities": ["P"], "capability_mask": {},
    ...                                   "requirement_mask": {"fetch": []}, "bootstrap": 10})
    >>> labels = pd.DataFrame({"task": ["look"] * 2 + ["fetch"], "scout": [1, 2, 0], "lifter": [0, 0, 1],
    ...     "valid": [False, True, True], "n_trials": [5] * 3, "n_success": [1, 5, 5],
    ...     "required_successes": [4] * 3})
    >>> report = bootstrap_from_labels(labels, config)
    >>> report["degenerate"]  # 3 of 10 replicates drew the invalid look team twice
    {'look': 3, 'fetch': 0}
    >>> [row["pi"] for row in report["acceptance"]]  # (2, 0) is accepted by the other 7
    [0.0, 0.7, 1.0]
    """
    n_boot = int(config.learning.bootstrap)
    empty: dict[str, Any] = {"n_boot": 0, "A": [], "b": [], "acceptance": [], "agents_alone": []}
    if n_boot == 0:
        return empty
    capability_mask, requirement_mask = masks_from_config(config)
    teams, tasks, valid = labelled_samples(labels, config)
    _check_positives(tasks, valid, requirement_mask, config)
    missing = [c for c in ("n_trials", "n_success", "required_successes") if c not in labels.columns]
    if missing:
        raise DataError(f"labels table: missing column(s) {missing}, which the bootstrap relabels from")
    learning = config.learning
    boot = ModelBootstrap(
        capability_mask,
        requirement_mask,
        n_boot=n_boot,
        learner_options={
            "alpha_b": learning.alpha_b,
            "alpha_a": learning.alpha_a,
            "backend": learning.backend,
            "use_negatives": learning.use_negatives,
            "negative_options": learning.negative_options.options() or None,
        },
        workers=workers,
        executor=executor,
        random_state=np.random.default_rng(config.seed),
    ).fit(
        teams,
        tasks,
        valid,
        n_trials=labels["n_trials"].to_numpy(),
        n_success=labels["n_success"].to_numpy(),
        required=labels["required_successes"].to_numpy(),
    )
    names = (config.agent_type_names, learning.capabilities, config.task_names)
    accept, agents = bootstrap_tables(boot, teams, tasks, names, labels=valid)
    return {
        "n_boot": n_boot,
        "level": 0.9,
        "tol": boot.tol_,
        "A": _finite_lists(boot.capabilities_),
        "b": _finite_lists(boot.requirements_),
        "degenerate": dict(zip(config.task_names, map(int, boot.degenerate_.sum(axis=0)), strict=True)),
        "acceptance": accept.to_dict("records"),
        "agents_alone": [
            {key: _finite(v) if isinstance(v, float) else v for key, v in row.items()}
            for row in agents.to_dict("records")
        ],
    }


def _finite_lists(values: np.ndarray) -> list[Any]:
    """Nested lists for JSON with None for inf/NaN (read back as inf by `bootstrap_samples`)."""
    out = np.asarray(values, dtype=float).astype(object)
    out[~np.isfinite(np.asarray(values, dtype=float))] = None
    return list(out.tolist())


def bootstrap_samples(report: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, float]:
    """(A samples (S, C, K), b samples (S, C, M) with inf restored, tol) from a bootstrap.json dict."""
    if not report.get("n_boot"):
        raise DataError(
            "bootstrap.json holds no refits: set learning.bootstrap (e.g. 200) and rerun the learn stage"
        )
    b = np.array(report["b"], dtype=float)
    return np.array(report["A"], dtype=float), np.where(np.isnan(b), np.inf, b), float(report["tol"])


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


def _finite(value: float) -> float | None:
    """A float for JSON; None for NaN/inf (an LP that was not solved or is unbounded)."""
    value = float(value)
    return value if math.isfinite(value) else None


def _capability_names(learner: CapabilityLearner, configured: list[str]) -> list[str]:
    """The config's capability names, or learned_0... when an inferred pattern has another count."""
    n_learned = learner.capabilities_.shape[0]
    if n_learned == len(configured):
        return list(configured)
    return [f"learned_{c}" for c in range(n_learned)]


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
