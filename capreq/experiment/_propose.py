"""Propose the next teams to try on a real rig: the experiment's trials so far -> an ActiveSampler -> a CSV.

The state is the experiment's own trials table (``data/<experiment>/trials.parquet``): each
`propose_trials` call labels it, tells an `ActiveSampler` every label (an undecided one as uncertain;
`capreq.experiment._rounds.sampler_from_trials`, as the pipeline's active rounds do), and asks for
the next teams, which are never a team already labelled with certainty or implied; the rig's
results come back with ``capreq import-trials FILE CONFIG --append``. So the loop survives
restarts, and nothing but the trials table needs keeping.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from capreq.config import ExperimentConfig
from capreq.experiment._rounds import sampler_from_trials
from capreq.space import team_id
from capreq.trials import StoppingRule, label_trials

PROPOSAL_COLUMNS = ("task", "team", "trial", "completed", "completion_s", "failure")
UNFILLED = "?"  # the import refuses it (blank would read as "not completed", a silent failure)


def propose_trials(config: ExperimentConfig, trials: pd.DataFrame | None, n: int) -> pd.DataFrame:
    """The trials to run next: up to `n` teams, each with the trials its label could be decided by.

    Parameters
    ----------
    config : ExperimentConfig
        The tasks, their spaces, the learning masks and the labeling rule (N = ``sim.trials``).
    trials : DataFrame or None
        The experiment's trials so far (None or empty: none yet).
    n : int
        Teams to propose.

    Returns
    -------
    DataFrame
        `PROPOSAL_COLUMNS`, one row per trial to run, ``completion_s`` and ``failure`` left blank
        for the rig's results and ``completed`` set to `UNFILLED` ("?"), which the import refuses,
        so a row nobody filled in cannot pass as a failed trial. Empty when nothing is left to learn: every
        team of every task is labelled with certainty or implied by the labels so far.

    Raises
    ------
    DataError
        When the trials are malformed, or certain labels contradict monotonicity (a valid team below
        an invalid one of the same task).

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> first = propose_trials(config, None, 2)
    >>> first.columns.tolist(), len(first) >= 2
    (['task', 'team', 'trial', 'completed', 'completion_s', 'failure'], True)
    """
    sampler = sampler_from_trials(config, trials, seed=config.seed)
    progress: dict[tuple[int, str], tuple[int, int]] = {}
    if trials is not None and len(trials):
        labels = label_trials(trials, config)
        index = {name: i for i, name in enumerate(config.task_names)}
        for task, team, k, m in zip(
            labels["task"].map(index), labels["team_id"], labels["n_success"], labels["n_trials"], strict=True
        ):
            progress[(int(task), str(team))] = (int(k), int(m))
    if sampler.done_:
        return pd.DataFrame(columns=list(PROPOSAL_COLUMNS))
    stopping = StoppingRule.from_config(config)
    asked_tasks, asked_teams = sampler.ask(n)
    rows = []
    for task, counts in zip(asked_tasks.tolist(), asked_teams, strict=True):
        team = team_id(counts)
        k, done = progress.get((task, team), (0, 0))
        step = max(1, stopping.trials_to_decide(k, done))
        for trial in range(done, done + step):
            rows.append({"task": config.task_names[task], "team": team, "trial": trial})
    frame = pd.DataFrame(rows)
    for column in PROPOSAL_COLUMNS[3:]:
        frame[column] = np.nan if column != "failure" else ""
    frame["completed"] = UNFILLED
    return frame[list(PROPOSAL_COLUMNS)]
