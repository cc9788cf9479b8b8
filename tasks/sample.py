"""The sample stage as a Prefect task: teams.parquet from the config."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from prefect import task

from capreq.config import ExperimentConfig
from capreq.io import write_parquet
from capreq.pipeline import artifact_path, stage_outputs
from capreq.trials import sample_teams
from tasks.common import log, stage_policy


@task(name="sample", cache_policy=stage_policy("sample"), persist_result=True)
def sample(config: ExperimentConfig, exp_dir: str, inputs: dict[str, Any]) -> dict[str, Any]:
    """Draw the teams to try for every task (seeded by config.seed) and write teams.parquet."""
    teams = sample_teams(config, np.random.default_rng(config.seed))
    write_parquet(teams, artifact_path(exp_dir, "teams"))
    log(f"sampled {len(teams)} teams over {teams['task'].nunique()} tasks -> {Path(exp_dir)}")
    return stage_outputs(exp_dir, "sample")
