"""The label and learn stages without Prefect, from a trials table: computed first, then written.

What `write_learned` writes is what the stages write, with each stage's provenance
(`capreq.pipeline.record_provenance`, by the command named in `by`): `capreq doctor` then knows
who rewrote the learn artifacts of a folder a run made, and a command reading the model knows
which trials it came from. Labelling and learning are computed before anything is written
(`learn_from_trials`, then `write_learned`), so a refusal leaves the folder as it was.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from capreq.artifacts import artifact_path
from capreq.config import ExperimentConfig
from capreq.io import write_bytes_atomic, write_json, write_parquet
from capreq.learn import bootstrap_from_labels, implied_counts, learn_from_labels
from capreq.model import CapabilityModel
from capreq.pipeline import record_provenance
from capreq.trials import label_table, label_trials, task_space


@dataclass
class Learned:
    """The label and learn stages' results, computed before any is written (`learn_from_trials`).

    Attributes
    ----------
    labels : DataFrame
        The validity labels (labels.parquet).
    model : CapabilityModel
        The learned A and b (model.json, capabilities.parquet, requirements.parquet).
    report : dict
        The learn report (learn_report.json).
    label_table : DataFrame
        The paper's Table III (label_table.parquet).
    bootstrap : dict
        The ``learning.bootstrap`` refits (bootstrap.json; n_boot 0 without them).
    """

    labels: pd.DataFrame
    model: CapabilityModel
    report: dict[str, Any]
    label_table: pd.DataFrame
    bootstrap: dict[str, Any]


def learn_from_trials(trials: pd.DataFrame, config: ExperimentConfig) -> Learned:
    """The label and learn stages' results from a trials table, computed without writing anything.

    Parameters
    ----------
    trials : DataFrame
        The trials table (simulated or imported).
    config : ExperimentConfig
        The experiment config.

    Returns
    -------
    Learned
        The labels, the model, the learn report, the label table and the bootstrap refits.

    Raises
    ------
    DataError, ConfigError, UnboundedError
        From labelling and learning (a task that requires a capability but has no valid team, ...).
    """
    labels = label_trials(trials, config)
    model, report = learn_from_labels(labels, config)
    implied = implied_counts(config, [task_space(config, t) for t in config.tasks], labels)
    table = label_table(trials, labels, config, model).merge(implied, on="task", how="left")
    # learning.bootstrap refits on the runner's worker count, as the learn stage (n_boot 0 when unset)
    boot = bootstrap_from_labels(labels, config, workers=config.runner.workers)
    return Learned(labels, model, report, table, boot)


def write_learned(learned: Learned, exp_dir: str | Path, *, by: str) -> None:
    """Write the label and learn stages' artifacts (atomically) and record their provenance.

    The trials they came from are the experiment's trials.parquet as it is on disk: write it first.

    Parameters
    ----------
    learned : Learned
        What `learn_from_trials` computed.
    exp_dir : str or Path
        The experiment's folder.
    by : str
        The command recorded as their writer ("capreq import-trials --learn", ...).
    """
    model = learned.model
    write_parquet(learned.labels, artifact_path(exp_dir, "labels"))
    record_provenance(exp_dir, "label", by=by)
    write_parquet(model.capability_table(), artifact_path(exp_dir, "capabilities"))
    write_parquet(model.requirement_table(), artifact_path(exp_dir, "requirements"))
    write_bytes_atomic(artifact_path(exp_dir, "model"), model.to_json().encode())
    write_json(learned.report, artifact_path(exp_dir, "learn_report"))
    write_parquet(learned.label_table, artifact_path(exp_dir, "label_table"))
    write_json(learned.bootstrap, artifact_path(exp_dir, "bootstrap"))
    record_provenance(exp_dir, "learn", by=by)


def label_and_learn(
    trials: pd.DataFrame,
    config: ExperimentConfig,
    exp_dir: str | Path,
    *,
    by: str = "capreq.experiment.label_and_learn",
) -> tuple[pd.DataFrame, CapabilityModel, dict[str, Any], pd.DataFrame]:
    """The label and learn stages without Prefect, writing their artifacts under exp_dir (atomically).

    Everything is computed before the first file is written: a refusal (a task with no valid
    team, ...) leaves `exp_dir` as it was.

    Parameters
    ----------
    trials : DataFrame
        The trials table (simulated or imported); the experiment's trials.parquet, when it has one,
        is recorded as what the labels came from.
    config : ExperimentConfig
        The experiment config.
    exp_dir : str or Path
        The experiment's folder: labels.parquet, capabilities.parquet, requirements.parquet,
        model.json, learn_report.json, label_table.parquet and bootstrap.json are written there.
    by : str, optional
        The command recorded as their writer.

    Returns
    -------
    labels : DataFrame
        The labels (`capreq.trials.label_trials`).
    model : CapabilityModel
        The learned model.
    report : dict
        The learn report.
    label_table : DataFrame
        The paper's Table III (`capreq.trials.label_table`).

    Raises
    ------
    DataError, ConfigError
        From labelling and learning.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> import pathlib
    >>> import tempfile
    >>> import pandas as pd
    >>> trials = pd.DataFrame(
    ...     {
    ...         "task": ["look"] * 4 + ["fetch"] * 4,
    ...         "team_id": ["1-0", "1-0", "0-1", "0-1", "0-1", "0-1", "0-2", "0-2"],
    ...         "trial": [0, 1] * 4,
    ...         "completion_s": [2.5, 3.0, 13.5, 14.0, 19.0, 18.5, 10.0, 8.5],
    ...     }
    ... )
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     labels, model, report, table = label_and_learn(trials, config, tmp)
    >>> labels[["task", "team_id", "valid"]].to_dict("list")  # doctest: +NORMALIZE_WHITESPACE
    {'task': ['look', 'look', 'fetch', 'fetch'], 'team_id': ['1-0', '0-1', '0-1', '0-2'],
     'valid': [True, False, False, True]}
    >>> model.A.tolist(), table["n_valid"].tolist()
    ([[1.0, 0.0], [0.0, 1.0]], [1, 1])
    """
    learned = learn_from_trials(trials, config)
    write_learned(learned, exp_dir, by=by)
    return learned.labels, learned.model, learned.report, learned.label_table
