"""Active sampling in the pipeline: rounds of ask -> simulate -> label -> tell on one experiment's trials.

With ``sampling.strategy: active`` the sample stage does not draw its teams at once: each round
rebuilds an `ActiveSampler` from the trials so far (labelled as the label stage labels them, a team
its sequential rule has not decided yet told as uncertain), asks ``sampling.batch`` teams per task,
runs their trials with the simulate stage's own sweep (each finished trial lands in ``trials.d/``, so
a killed round loses none) and stops when every team of every task is labelled or implied, or
``sampling.max_trials`` trials have run. The state between rounds is the trials alone, so a round
is a pure function of the config and the rounds before it (what `tasks/active.py` caches).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from capreq.artifacts import ACTIVE_ROUNDS_FILE
from capreq.config import ExperimentConfig
from capreq.learn import ActiveSampler, sampler_from_labels
from capreq.sim import run_sweep
from capreq.space import team_id
from capreq.trials import label_trials, task_space

ROUNDS_FILE = ACTIVE_ROUNDS_FILE  # round, task, team_id, the team's counts, trials, valid, label
ROUND_COLUMNS = ("round", "task", "team_id")


def sampler_from_trials(config: ExperimentConfig, trials: pd.DataFrame | None, seed: int) -> ActiveSampler:
    """An `ActiveSampler` over the config's task spaces told every label the trials give.

    Parameters
    ----------
    config : ExperimentConfig
        Tasks, spaces, learning masks and options, the labeling rule.
    trials : DataFrame or None
        Trials so far (None or empty: a fresh sampler).
    seed : int
        The sampler's seed (ties between equally good queries).

    Returns
    -------
    ActiveSampler
    """
    spaces = [task_space(config, task) for task in config.tasks]
    labels = label_trials(trials, config) if trials is not None and len(trials) else None
    return sampler_from_labels(config, spaces, labels, seed)


def teams_table(config: ExperimentConfig, tasks: np.ndarray, teams: np.ndarray) -> pd.DataFrame:
    """A teams table (task, team_id, one count column per agent type) of asked teams."""
    frame = pd.DataFrame(np.asarray(teams, dtype=np.int64), columns=config.agent_type_names)
    frame.insert(0, "team_id", [team_id(t) for t in frame.to_numpy()])
    frame.insert(0, "task", [config.task_names[int(t)] for t in tasks])
    return frame


def next_round(config: ExperimentConfig, trials: pd.DataFrame | None, round_index: int) -> pd.DataFrame:
    """The teams of the next round (a teams table; empty when nothing is left or the budget is spent)."""
    budget = config.sampling.max_trials
    if budget is not None and trials is not None and len(trials) >= budget:
        return teams_table(config, np.zeros(0, int), np.zeros((0, len(config.agent_types)), int))
    sampler = sampler_from_trials(config, trials, seed=config.seed + round_index)
    if sampler.done_:
        return teams_table(config, np.zeros(0, int), np.zeros((0, len(config.agent_types)), int))
    tasks, teams = sampler.ask(config.sampling.batch * len(config.tasks))
    return teams_table(config, tasks, teams)


def run_round(
    config: ExperimentConfig, exp_dir: str | Path, trials: pd.DataFrame | None, round_index: int
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """One round: ask, run the asked teams' trials (resumably, in ``trials.d/``), return both.

    Returns
    -------
    (teams, trials) : DataFrames
        The round's teams table (empty: the rounds are over) and its trials.
    """
    teams = next_round(config, trials, round_index)
    if teams.empty:
        return teams, pd.DataFrame()
    return teams, run_sweep(config, teams, Path(exp_dir), workers=config.sim.workers)


def rounds_table(config: ExperimentConfig, rounds: list[pd.DataFrame], trials: pd.DataFrame) -> pd.DataFrame:
    """Each round's teams with their trials and labels, then every implied team and when it was.

    The rounds are replayed on one sampler, each told its teams' labels from all the trials (a team
    asked again after an undecided label is told once, in its first round), so an implied team's
    round is the one whose labels first implied it: how the boundary moved, round by round.

    Columns: round, task, team_id, one count column per agent type, n_trials, valid, label ("told":
    from the team's own trials; "implied": every model consistent with the told labels agrees).
    """
    labels = label_trials(trials, config) if len(trials) else pd.DataFrame(columns=["task", "team_id"])
    told = pd.concat([r.assign(round=i) for i, r in enumerate(rounds)], ignore_index=True)
    told = told.drop_duplicates(["task", "team_id"], keep="first")
    if len(labels):
        told = told.merge(
            labels[["task", "team_id", "n_trials", "valid", "decided"]], on=["task", "team_id"], how="left"
        )
    told["label"] = "told"
    implied = _implied_by_round(config, told)
    columns = [*ROUND_COLUMNS, *config.agent_type_names, "n_trials", "valid", "label"]
    return pd.concat([told, implied], ignore_index=True)[columns]


def _implied_by_round(config: ExperimentConfig, told: pd.DataFrame) -> pd.DataFrame:
    """The implied teams (a teams table with round, n_trials 0, valid, label) of replayed rounds."""
    sampler = sampler_from_trials(config, None, seed=config.seed)
    index = {name: i for i, name in enumerate(config.task_names)}
    first = [np.full(len(space.enumerate()), -1) for space in sampler.spaces]
    for round_index, group in told[told["valid"].notna()].groupby("round", sort=True):
        sampler.tell(
            group["task"].map(index).to_numpy(),
            group[config.agent_type_names].to_numpy(),
            group["valid"].astype(bool).to_numpy(),
            certain=group["decided"].astype(bool).to_numpy(),
        )
        for when, mask in zip(first, sampler.implied_masks(), strict=True):
            when[mask & (when < 0)] = int(round_index)
    teams, tasks, valid = sampler.implied_labels()
    when = np.concatenate([w[m] for w, m in zip(first, sampler.implied_masks(), strict=True)])
    return teams_table(config, tasks, teams).assign(round=when, n_trials=0, valid=valid, label="implied")
