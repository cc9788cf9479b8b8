"""The sample stage as a Prefect task: teams.parquet from the config."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from prefect import task

from capreq.artifacts import artifact_path, stage_outputs
from capreq.config import ExperimentConfig
from tasks.common import log, stage_policy


@task(name="sample", cache_policy=stage_policy("sample"), persist_result=True)
def sample(config: ExperimentConfig, exp_dir: str, inputs: dict[str, Any]) -> dict[str, Any]:
    """Draw the teams to try for every task (seeded by config.seed) and write teams.parquet."""
    import numpy as np

    from capreq.io import write_parquet
    from capreq.sampling import sample_teams

    teams = sample_teams(config, np.random.default_rng(config.seed))
    write_parquet(teams, artifact_path(exp_dir, "teams"))
    log(f"sampled {len(teams)} teams over {teams['task'].nunique()} tasks -> {Path(exp_dir)}")
    return stage_outputs(exp_dir, "sample")
