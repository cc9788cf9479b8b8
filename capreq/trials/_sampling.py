"""The sample stage: per task, all teams of its configuration space or a seeded random subset."""

from __future__ import annotations

import numpy as np
import pandas as pd

from capreq.config import ExperimentConfig, TaskConfig
from capreq.space import TeamSpace, team_id


def task_space(config: ExperimentConfig, task: TaskConfig) -> TeamSpace:
    """The configuration space a task admits under the config's sampling limits.

    Parameters
    ----------
    config : ExperimentConfig
        Gives the agent types and ``sampling.max_per_type`` / ``max_team_size``.
    task : TaskConfig
        Gives ``allowed_types`` and ``required_any``.

    Returns
    -------
    TeamSpace

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> task_space(config, config.task("fetch")).enumerate().tolist()
    [[0, 1], [0, 2]]
    """
    return TeamSpace.from_names(
        config.agent_type_names,
        config.sampling.max_per_type,
        allowed_types=task.allowed_types,
        max_team_size=config.sampling.max_team_size,
        required_any=task.required_any,
    )


def sample_teams(config: ExperimentConfig, rng: np.random.Generator) -> pd.DataFrame:
    """The sample stage: the teams to try, per task all of its space or `n_samples` random teams.

    Parameters
    ----------
    config : ExperimentConfig
        The tasks (with their ``n_samples``) and the sampling limits.
    rng : numpy.random.Generator
        Draws the random subsets (tasks without ``n_samples`` take their whole space).

    Returns
    -------
    DataFrame
        Columns task, team_id, then one count column per agent type; tasks in config order,
        teams of a task in lexicographic order.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> import numpy as np
    >>> teams = sample_teams(config, np.random.default_rng(0))
    >>> teams[teams["task"] == "fetch"].to_dict("list")
    {'task': ['fetch', 'fetch'], 'team_id': ['0-1', '0-2'], 'scout': [0, 0], 'lifter': [1, 2]}
    >>> len(teams)
    10
    """
    frames = []
    for task in config.tasks:
        space = task_space(config, task)
        n = task.n_samples if task.n_samples is not None else space.count()
        teams = space.sample(n, rng)
        frame = pd.DataFrame(teams, columns=config.agent_type_names)
        frame.insert(0, "team_id", [team_id(t) for t in teams])
        frame.insert(0, "task", task.name)
        frames.append(frame)
    return pd.concat(frames, ignore_index=True)


def space_sizes(config: ExperimentConfig) -> dict[str, int]:
    """Number of teams in each task's configuration space.

    Parameters
    ----------
    config : ExperimentConfig
        The tasks and the sampling limits.

    Returns
    -------
    dict of str to int
        Task name -> size of its space.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> space_sizes(config)
    {'look': 8, 'fetch': 2}
    """
    return {task.name: task_space(config, task).count() for task in config.tasks}
