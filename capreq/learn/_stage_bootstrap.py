"""The learn stage's bootstrap (bootstrap.json): the refits run from the labels, and read back."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from capreq.config import ExperimentConfig
from capreq.errors import DataError
from capreq.learn._bootstrap import ModelBootstrap, bootstrap_tables
from capreq.learn._stage_inputs import check_positives, labelled_samples, masks_from_config
from capreq.learn._stage_report import finite_or_none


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
    check_positives(tasks, valid, requirement_mask, config)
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
            {key: finite_or_none(v) if isinstance(v, float) else v for key, v in row.items()}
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
