"""The learn stage's inputs: the sparsity masks from the config and the learner's arrays from the labels.

Also the check that every task requiring a capability has a valid team (else its b is unbounded),
which the fit and the bootstrap both run first.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from capreq.config import ExperimentConfig
from capreq.errors import ConfigError, DataError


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


def check_positives(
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
