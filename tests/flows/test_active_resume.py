"""Active rounds in the pipeline: a stage that dies mid-way resumes from its finished rounds' cache."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from prefect import flow

import tasks.active
from capreq.experiment._rounds import run_round
from tests.helpers import tiny_config


class Killed(Exception):
    """Stands in for the run dying after some rounds (kill -9 writes nothing at all either)."""


def active_config(tmp_path: Path):
    config = tiny_config(tmp_path)
    sampling = config.sampling.model_copy(update={"strategy": "active", "batch": 1})
    return config.model_copy(update={"sampling": sampling})


def test_finished_rounds_come_back_from_the_cache_after_the_stage_dies(
    tmp_path: Path, prefect_harness: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    config = active_config(tmp_path)
    exp_dir = str(config.experiment_dir())
    ran: list[int] = []

    def counted(config, exp_dir, trials, round_index):
        if die_at is not None and round_index == die_at:
            raise Killed
        ran.append(round_index)
        return run_round(config, exp_dir, trials, round_index)

    monkeypatch.setattr(tasks.active, "run_round", counted)

    @flow(name="active-sample-test")
    def sample() -> dict:
        stage = tasks.active.active_sample.with_options(refresh_cache=True)  # as after a kill: forced
        return stage(config, exp_dir, {})

    die_at: int | None = 2
    with pytest.raises(Killed):
        sample()
    assert ran == [0, 1]
    die_at = None
    sample()
    assert ran[:3] == [0, 1, 2]  # rounds 0 and 1 were not run again; the last round asks nothing
    rounds = pd.read_parquet(Path(exp_dir) / "active_rounds.parquet")
    assert set(rounds["round"]) - {-1} == set(range(len(ran) - 1))
