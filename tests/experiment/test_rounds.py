"""Active rounds on the example experiment: ask -> simulate -> label -> tell until nothing is left."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from capreq.artifacts import ACTIVE_ROUNDS_FILE, artifact_path
from capreq.config import example_config
from capreq.config._schema import SamplingConfig
from capreq.experiment import learn_from_trials, write_learned
from capreq.experiment._rounds import next_round, rounds_table, run_round, sampler_from_trials
from capreq.io import write_parquet
from capreq.learn import implied_counts, sampler_from_labels
from capreq.trials import label_trials, task_space
from capreq.viz import read_recording, record_model


def active_config(tmp_path: Path, **sampling: object):
    config = example_config(data_dir=str(tmp_path / "data"))
    update = config.sampling.model_copy(update={"strategy": "active", **sampling})
    return config.model_copy(update={"sampling": update})


def run_all(config, exp_dir: Path) -> tuple[list[pd.DataFrame], pd.DataFrame]:
    rounds: list[pd.DataFrame] = []
    trials = pd.DataFrame()
    while True:
        teams, new = run_round(config, exp_dir, trials if len(trials) else None, len(rounds))
        if teams.empty:
            return rounds, trials
        rounds.append(teams)
        trials = pd.concat([trials, new], ignore_index=True)


def test_rounds_run_until_every_team_is_told_or_implied(tmp_path: Path) -> None:
    config = active_config(tmp_path)
    exp_dir = config.experiment_dir()
    rounds, trials = run_all(config, exp_dir)
    assert rounds and sampler_from_trials(config, trials, seed=0).done_
    asked = pd.concat(rounds)
    assert not asked.duplicated(["task", "team_id"]).any()  # never a team told before
    assert all(len(r) <= config.sampling.batch * len(config.tasks) for r in rounds)
    table = rounds_table(config, rounds, trials)
    told = table[table["label"] == "told"]
    labels = label_trials(trials, config).set_index(["task", "team_id"])["valid"]
    assert told.set_index(["task", "team_id"])["valid"].equals(
        labels.loc[told.set_index(["task", "team_id"]).index]
    )
    spaces = sum(len(s.enumerate()) for s in sampler_from_trials(config, None, 0).spaces)
    assert len(table) == spaces  # every team: told in a round or implied
    # an implied team's round is the first whose labels imply it: told up to there, they do
    implied = table[table["label"] == "implied"]
    assert implied["round"].between(0, len(rounds) - 1).all()
    r = int(implied["round"].max())
    up_to = label_trials(trials, config).merge(told[told["round"] <= r][["task", "team_id"]])
    again_implied = sampler_from_labels(config, sampler_from_trials(config, None, 0).spaces, up_to, 0)
    _, tasks, _ = again_implied.implied_labels()
    assert len(tasks) >= int((implied["round"] <= r).sum())
    # the same config gives the same rounds (the state is the trials alone)
    again, _ = run_all(config, exp_dir)
    assert all(a.equals(b) for a, b in zip(rounds, again, strict=True))


def test_the_trial_budget_stops_the_rounds(tmp_path: Path) -> None:
    config = active_config(tmp_path, max_trials=3, batch=1)
    rounds, trials = run_all(config, config.experiment_dir())
    assert len(trials) >= 3
    before_last = sum(len(r) for r in rounds[:-1])
    assert before_last == 0 or len(trials) - len(rounds[-1]) * config.sim.trials < 3
    assert next_round(config, trials, len(rounds)).empty


def test_active_fields_keep_older_cache_keys() -> None:
    assert SamplingConfig().model_dump() == {"max_per_type": 4, "max_team_size": 4}
    assert SamplingConfig(strategy="active", batch=3).model_dump() == {
        "max_per_type": 4,
        "max_team_size": 4,
        "strategy": "active",
        "batch": 3,
    }
    assert np.all(
        SamplingConfig.model_validate(SamplingConfig(strategy="active").model_dump()).strategy == "active"
    )


def test_the_label_table_counts_told_and_implied_teams_per_task(tmp_path: Path) -> None:
    config = active_config(tmp_path)
    rounds, trials = run_all(config, config.experiment_dir())
    labels = label_trials(trials, config)
    spaces = [task_space(config, t) for t in config.tasks]
    counts = implied_counts(config, spaces, labels).set_index("task")
    table = rounds_table(config, rounds, trials)
    implied = table[table["label"] == "implied"]
    for task, space in zip(config.task_names, spaces, strict=True):
        row = counts.loc[task]
        assert row["n_implied"] == int((implied["task"] == task).sum())
        assert row["n_implied_valid"] == int(implied.loc[implied["task"] == task, "valid"].sum())
        assert row["n_told"] + row["n_implied"] == len(space.enumerate())  # the rounds ran to done
    # a valid team below an invalid one: no monotone model fits, nothing is implied with certainty
    first = labels[labels["task"] == config.task_names[0]].sort_values(config.agent_type_names)
    flipped = labels.copy()
    flipped.loc[first.index[0], "valid"], flipped.loc[first.index[-1], "valid"] = True, False
    assert implied_counts(config, spaces, flipped)["n_implied"].isna().all()


def test_the_model_recording_shows_the_rounds_of_an_active_experiment(tmp_path: Path) -> None:
    config = active_config(tmp_path)
    exp_dir = config.experiment_dir()
    rounds, trials = run_all(config, exp_dir)
    write_parquet(trials, artifact_path(exp_dir, "trials"))
    write_learned(learn_from_trials(trials, config), exp_dir, by="test")
    write_parquet(rounds_table(config, rounds, trials), exp_dir / ACTIVE_ROUNDS_FILE)
    table = pd.read_parquet(artifact_path(exp_dir, "label_table"))
    assert {"n_told", "n_implied", "n_implied_valid"} <= set(table.columns)
    rows = read_recording(record_model(config, tmp_path / "model.rrd"))
    asked = [e for e in rows if e.startswith("/active/teams/") and e.endswith("/plane/asked")]
    assert len(asked) == len(config.tasks)
