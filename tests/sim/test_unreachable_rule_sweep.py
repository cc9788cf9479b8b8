"""A sweep under a rule its trials can never satisfy still runs every team (each is labelled invalid)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from capreq.config import example_config
from capreq.sim import run_sweep
from capreq.trials import label_trials, sample_teams


@pytest.mark.parametrize("sequential", ["none", "curtail"])
def test_every_sampled_team_gets_a_trial_and_an_invalid_label_under_an_unreachable_rule(
    tmp_path: Path, sequential: str
) -> None:
    # 2 trials at wilson 0.8 / 0.9: required_successes is 3, no team can be valid
    config = example_config(labeling={"rule": "wilson", "sequential": sequential})
    teams = sample_teams(config, np.random.default_rng(0))
    trials = run_sweep(config, teams, tmp_path, workers=1)
    assert set(zip(trials["task"], trials["team_id"], strict=True)) == set(
        zip(teams["task"], teams["team_id"], strict=True)
    )
    with pytest.warns(UserWarning, match="can never reach"):
        labels = label_trials(trials, config)
    assert len(labels) == len(teams[["task", "team_id"]].drop_duplicates()) and not labels["valid"].any()
