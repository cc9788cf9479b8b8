"""propose_trials after each appended batch of results: never a team told with certainty or implied."""

from __future__ import annotations

import numpy as np
import pandas as pd

from capreq.config import example_config
from capreq.experiment import propose_trials
from capreq.experiment._rounds import sampler_from_trials
from capreq.learn._active import IMPLIED, TOLD
from capreq.trials import label_trials


def rig_results(proposal: pd.DataFrame) -> pd.DataFrame:
    """Trial rows as an import gives them: a team of at least two robots finishes in 1 s."""
    done = proposal["team"].map(lambda team: sum(int(c) for c in team.split("-")) >= 2)
    rows = proposal.assign(completed=done, completion_s=np.where(done, 1.0, np.nan))
    counts = rows["team"].str.split("-", expand=True).astype(int)
    config = example_config()
    counts.columns = config.agent_type_names
    return pd.concat([rows.rename(columns={"team": "team_id"}), counts], axis=1)


def test_proposals_skip_every_team_told_or_implied() -> None:
    config = example_config()
    trials: pd.DataFrame | None = None
    for _ in range(10):
        proposal = propose_trials(config, trials, 3)
        if proposal.empty:
            break
        sampler = sampler_from_trials(config, trials, seed=config.seed)
        for task, team in proposal[["task", "team"]].drop_duplicates().itertuples(index=False):
            lattice = sampler._lattices()[config.task_names.index(task)]
            state = lattice.state[lattice.index[tuple(int(c) for c in team.split("-"))]]
            assert state not in (TOLD, IMPLIED), (task, team)
        new = rig_results(proposal)
        trials = new if trials is None else pd.concat([trials, new], ignore_index=True)
        assert not trials.duplicated(["task", "team_id", "trial"]).any()
    else:
        raise AssertionError("propose never ran out of teams to propose")
    assert trials is not None and sampler_from_trials(config, trials, seed=0).done_
    assert len(label_trials(trials, config)) < sum(len(s.enumerate()) for s in sampler.spaces)
