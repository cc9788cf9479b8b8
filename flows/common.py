"""Running one stage inside a flow: decide cached vs forced, call its task, record what happened."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from capreq.config import ExperimentConfig
from capreq.errors import DataError
from capreq.pipeline import (
    ARTIFACTS,
    StagePlan,
    StageRecord,
    artifact_path,
    current_digests,
    main_artifact,
    missing_outputs,
    producer,
    required_inputs,
    stage_spec,
    stale_outputs,
)
from flows.logs import run_logger
from tasks import stage_task
from tasks.active import active_sample
from tasks.common import configured, report_progress


def check_inputs(config: ExperimentConfig, exp_dir: Path, stage: str) -> None:
    """Fail early, naming the stage to run, when an artifact this stage needs is not on disk."""
    for name, digest in current_digests(exp_dir, required_inputs(config, stage)).items():
        if digest is None:
            raise DataError(
                f"stage {stage!r} needs {artifact_path(exp_dir, name)}: run "
                f"`capreq run CONFIG --from {producer(name)}` first"
            )


def run_stage(config: ExperimentConfig, exp_dir: Path, plan: StagePlan) -> tuple[StageRecord, dict]:
    """Run (or fetch from cache) one stage; rerun it when an artifact it made is missing or changed."""
    stage = plan.stage
    missing = missing_outputs(exp_dir, stage)
    force = plan.action == "force" or bool(missing)
    note = plan.reason if plan.action == "force" else _missing_note(stage, missing)
    report_progress(stage, 0, 0)
    logger = run_logger()
    inputs = current_digests(exp_dir, stage_spec(stage).reads)
    logger.info(f"{stage}: reads {_listing(inputs) or 'the config only'}")
    started = time.perf_counter()
    state = _call(config, exp_dir, stage, force, inputs)
    result = state.result()
    if state.name == "Cached":
        changed = stale_outputs(exp_dir, result["digests"])
        if changed:  # someone edited or replaced an artifact: make it again from its inputs
            note = f"changed {', '.join(changed)}"
            logger.info(f"{stage}: the cached result does not match {note[8:]} on disk; remaking")
            state = _call(config, exp_dir, stage, True, inputs, remake=True)
            result = state.result()
    status = "cached" if state.name == "Cached" else "ran"
    if status == "ran" and not note:
        note = "config, inputs or code changed"
    record = StageRecord(stage, status, time.perf_counter() - started, main_artifact(exp_dir, stage), note)
    why = f" ({note})" if note else " (config, inputs and code unchanged)"
    logger.info(
        f"{stage}: {status}{why} in {record.seconds:.1f} s; "
        f"{'wrote' if status == 'ran' else 'kept'} {_listing(result.get('digests', {}))}"
    )
    return record, result


def _listing(digests: dict[str, str | None]) -> str:
    """Artifacts as 'trials.parquet (3f2a9c1b), ...' with the first digits of their digests."""
    return ", ".join(
        ARTIFACTS.get(name, name) + (f" ({digest[:8]})" if digest else " (not on disk)")
        for name, digest in digests.items()
    )


def _missing_note(stage: str, missing: list[str]) -> str:
    """Why a stage runs although not forced: some or all of its outputs are not on disk."""
    if not missing:
        return ""
    if len(missing) == len(stage_spec(stage).writes):
        return "not made yet"
    return f"missing {', '.join(missing)}"


def _call(
    config: ExperimentConfig,
    exp_dir: Path,
    stage: str,
    force: bool,
    inputs: dict[str, str | None],
    remake: bool = False,
) -> Any:
    """Call the stage's task with its input digests; returns its final Prefect state.

    A remake (the cached result's artifacts were changed on disk) is a second task run of the same
    stage; its name, `<stage>-remake`, tells the two apart in the UI's task graph.
    """
    chosen = stage_task(stage)
    if stage == "sample" and config.sampling.strategy == "active":  # rounds, not one draw
        chosen = active_sample
    task = configured(chosen, exp_dir, force)
    if remake:
        task = task.with_options(task_run_name=f"{stage}-remake")
    return task(config, str(exp_dir), inputs, return_state=True)
