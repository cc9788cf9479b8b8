"""The sample stage with ``sampling.strategy: active``: rounds of ask -> simulate -> label -> tell.

Each round is its own cached Prefect task (`active_round`), keyed by what a round depends on (the
config sections of the sample, simulate and label stages, the code of the sampler and of the round)
and by the teams every earlier round asked; so a killed run resumes at its last finished round, and
the round that was running loses none of its finished trials (they are in ``trials.d/``); each round
commits its cache record when it finishes, not when the stage does. The stage
task `active_sample` runs rounds until the sampler is done or ``sampling.max_trials`` is spent, and
writes ``teams.parquet`` (every asked team, for the simulate stage, which then only reads the trials
back) and ``active_rounds.parquet`` (each round's teams, then the implied labels).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
from prefect import task
from prefect.cache_policies import INPUTS, TASK_SOURCE, CachePolicy
from prefect.context import TaskRunContext
from prefect.transactions import CommitMode, transaction
from prefect.utilities.hashing import hash_objects

from capreq.artifacts import CACHE_DIR
from capreq.config import ExperimentConfig
from capreq.experiment._rounds import ROUNDS_FILE, rounds_table, run_round
from capreq.io import write_parquet
from capreq.pipeline import artifact_path, code_digest, stage_key_parts, stage_outputs
from tasks.common import log, report_progress

# The library code a round's result depends on, besides the sample/simulate/label stages' own.
ROUND_CODE = ("capreq.learn", "capreq.experiment._rounds", "capreq.space", "capreq.trials")


@dataclass
class RoundKey(CachePolicy):
    """Cache-key part of a round: the sample, simulate and label keys' config and code, and ours."""

    def compute_key(
        self, task_ctx: TaskRunContext, inputs: dict[str, Any], flow_parameters: dict[str, Any], **kwargs: Any
    ) -> str | None:
        """Hash the stages' key parts and the round code's digest."""
        config = (inputs or {}).get("config")
        if config is None:
            return None
        if not isinstance(config, ExperimentConfig):
            config = ExperimentConfig.model_validate(config)
        parts = {stage: stage_key_parts(config, stage) for stage in ("sample", "simulate", "label")}
        return hash_objects({**parts, "rounds": code_digest(ROUND_CODE)}, raise_on_failure=True)


ROUND_POLICY = RoundKey() + (INPUTS - "config" - "exp_dir" - "trials") + TASK_SOURCE


@task(name="active-round", cache_policy=ROUND_POLICY, persist_result=True)
def active_round(
    config: ExperimentConfig, exp_dir: str, round_index: int, asked_before: str, trials: list[dict]
) -> dict[str, Any]:
    """One round: the asked teams (records) and their trials (records); no teams: the rounds are over.

    `asked_before` (a digest of every earlier round's teams) keys the cache; `trials` are the trials
    so far (not part of the key: they follow from the earlier rounds).
    """
    teams, new_trials = run_round(config, exp_dir, pd.DataFrame(trials) if trials else None, round_index)
    return {"teams": teams.to_dict(orient="records"), "trials": new_trials.to_dict(orient="records")}


@task(name="sample-active", persist_result=False)
def active_sample(config: ExperimentConfig, exp_dir: str, inputs: dict[str, Any]) -> dict[str, Any]:
    """Run the active rounds into teams.parquet and active_rounds.parquet (see the module docstring)."""
    rounds: list[pd.DataFrame] = []
    trials: list[dict] = []
    digest = hashlib.sha256()
    while True:
        # A task's transaction nested in this one would commit (write its cache record) only when
        # this stage task commits: a killed stage would lose every finished round. Eager commits
        # write each round's record as it finishes.
        with transaction(commit_mode=CommitMode.EAGER):
            state = active_round.with_options(
                task_run_name=f"active-round-{len(rounds)}",
                result_storage=Path(exp_dir) / CACHE_DIR,  # beside every stage's cache records
            )(config, exp_dir, len(rounds), digest.hexdigest(), [*trials], return_state=True)
        result = state.result()
        if not result["teams"]:
            break
        round_teams = pd.DataFrame(result["teams"])
        rounds.append(round_teams)
        trials.extend(result["trials"])
        digest.update(round_teams.to_csv(index=False).encode())
        cached = " (cached)" if state.name == "Cached" else ""
        log(f"round {len(rounds) - 1}{cached}: {len(round_teams)} teams, {len(trials)} trials so far")
        report_progress("sample", len(trials), config.sampling.max_trials or 0)
    columns = ["task", "team_id", *config.agent_type_names]
    teams = pd.concat(rounds, ignore_index=True) if rounds else pd.DataFrame(columns=columns)
    write_parquet(teams.drop_duplicates(["task", "team_id"])[columns], artifact_path(exp_dir, "teams"))
    table = rounds_table(config, rounds, pd.DataFrame(trials))
    write_parquet(table, artifact_path(exp_dir, "teams").parent / ROUNDS_FILE)
    log(
        f"{len(rounds)} active rounds: {int((table['label'] == 'told').sum())} teams told, "
        f"{int((table['label'] == 'implied').sum())} implied, {len(trials)} trials"
    )
    return stage_outputs(exp_dir, "sample")
