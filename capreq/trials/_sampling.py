"""The sample stage: per task, all teams of its configuration space or a seeded random subset."""

from __future__ import annotations

import numpy as np
import pandas as pd

from capreq.config import ExperimentConfig, TaskConfig
from capreq.space import TeamSpace, team_id


def task_space(config: ExperimentConfig, task: TaskConfig) -> TeamSpace:
    """The configuration space a task admits under the config's sampling limits."""
    return TeamSpace.from_names(
        config.agent_type_names,
        config.sampling.max_per_type,
        allowed_types=task.allowed_types,
        max_team_size=config.sampling.max_team_size,
        required_any=task.required_any,
    )


def sample_teams(config: ExperimentConfig, rng: np.random.Generator) -> pd.DataFrame:
    """Teams to try: columns task, team_id, then one count column per agent type."""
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
    """Number of teams in each task's configuration space."""
    return {task.name: task_space(config, task).count() for task in config.tasks}
