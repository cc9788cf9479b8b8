"""An `ActiveSampler` told an experiment's labels, and per task how many labels the told ones imply."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from capreq.config import ExperimentConfig
from capreq.errors import DataError
from capreq.learn._active import ActiveSampler
from capreq.learn._stage_inputs import masks_from_config
from capreq.space import TeamSpace

IMPLIED_COLUMNS = ("n_told", "n_implied", "n_implied_valid")  # what `implied_counts` adds per task


def sampler_from_labels(
    config: ExperimentConfig, spaces: Sequence[TeamSpace], labels: pd.DataFrame | None, seed: int
) -> ActiveSampler:
    """An `ActiveSampler` over the tasks' spaces told every label of a labels table.

    Parameters
    ----------
    config : ExperimentConfig
        Tasks, learning masks and options.
    spaces : sequence of TeamSpace
        One space per task of the config, in its order.
    labels : DataFrame or None
        A labels table (`capreq.trials.label_trials`): a team its rule has not decided yet is told
        as uncertain (it implies nothing). None or empty: a fresh sampler.
    seed : int
        The sampler's seed (ties between equally good queries).

    Returns
    -------
    ActiveSampler
    """
    capability_mask, requirement_mask = masks_from_config(config)
    options = {"alpha_b": config.learning.alpha_b, "alpha_a": config.learning.alpha_a}
    sampler = ActiveSampler(spaces, capability_mask, requirement_mask, seed=seed, learner_options=options)
    if labels is not None and len(labels):
        index = {name: i for i, name in enumerate(config.task_names)}
        sampler.tell(
            labels["task"].map(index).to_numpy(),
            labels[config.agent_type_names].to_numpy(),
            labels["valid"].to_numpy(),
            certain=labels["decided"].to_numpy(),
        )
    return sampler


def implied_counts(
    config: ExperimentConfig, spaces: Sequence[TeamSpace], labels: pd.DataFrame
) -> pd.DataFrame:
    """Per task: teams told by their own trials (decided), teams those labels imply, implied valid.

    Implied: teams without a decided label of their own on which every model consistent with the
    decided labels agrees (dominance or the version space, `ActiveSampler`), so they need no trial.

    Returns
    -------
    DataFrame
        Columns task, n_told, n_implied, n_implied_valid (nullable integers); one row per task of
        the config. When the decided labels contradict monotonicity (noisy trials: a valid team
        below an invalid one) no model of this form fits them and the implied counts are NA.
    """
    n_tasks = len(config.tasks)
    decided = labels[labels["decided"]] if len(labels) else labels
    table = pd.DataFrame(
        {
            "task": config.task_names,
            "n_told": decided["task"].value_counts().reindex(config.task_names, fill_value=0).to_numpy(),
        }
    )
    try:
        sampler = sampler_from_labels(config, spaces, labels, seed=config.seed)
    except DataError:  # contradicting labels: nothing is implied with certainty
        return table.assign(n_implied=pd.NA, n_implied_valid=pd.NA).astype(
            {column: "Int64" for column in IMPLIED_COLUMNS}
        )
    _, tasks, valid = sampler.implied_labels()
    return table.assign(
        n_implied=np.bincount(tasks, minlength=n_tasks),
        n_implied_valid=np.bincount(tasks[valid], minlength=n_tasks),
    ).astype({column: "Int64" for column in IMPLIED_COLUMNS})
