"""Running one stage inside a flow: decide cached vs forced, call its task, record what happened."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from capreq.config import ExperimentConfig
from capreq.errors import DataError
from capreq.pipeline import (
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
from flows.logs import listing, outcome_line, run_logger
from tasks import stage_task
from tasks.cache_keys import CacheCheck
from tasks.common import cached_stage_task, configured, report_progress


def check_inputs(config: ExperimentConfig, exp_dir: Path, stage: str) -> None:
    """Fail early, naming the stage to run, when an artifact this stage needs is not on disk."""
    for name, digest in current_digests(exp_dir, required_inputs(config, stage)).items():
        if digest is None:
            raise DataError(
                f"stage {stage!r} needs {artifact_path(exp_dir, name)}: run "
                f"`capreq run CONFIG --from {producer(name)}` first"
            )


def run_stage(
    config: ExperimentConfig,
    exp_dir: Path,
    plan: StagePlan,
    check: CacheCheck | None = None,
    record_only: bool = False,
) -> tuple[StageRecord, dict]:
    """Run (or fetch from cache) one stage; rerun it when an artifact it made is missing or changed.

    `check` is what `tasks.cache_keys.check_cache` found before the flow started: a hit is fetched
    through a stand-in of the stage's task (the same key, so the same Cached task run), which
    imports nothing of the stage's own code. `record_only` (the Prefect record of a run answered
    from the cache, outside the experiment's lock) never runs or remakes the stage.
    """
    stage = plan.stage
    hit = check is not None and check.hit and check.key is not None
    missing = [] if hit else missing_outputs(exp_dir, stage)
    force = plan.action == "force" or bool(missing)
    note = plan.reason if plan.action == "force" else _missing_note(stage, missing)
    report_progress(stage, 0, 0)
    logger = run_logger()
    inputs = check.inputs if check is not None else current_digests(exp_dir, stage_spec(stage).reads)
    logger.info(f"{stage}: reads {listing(inputs) or 'the config only'}")
    started = time.perf_counter()
    key = check.key if hit and check is not None else None
    state = _call(config, exp_dir, stage, force, inputs, key=key, fallback=not record_only)
    result = state.result()
    if state.name == "Cached" and not hit and not record_only:  # a hit was compared just before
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
    logger.info(outcome_line(record, result.get("digests", {})))
    return record, result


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
    key: str | None = None,
    fallback: bool = True,
) -> Any:
    """Call the stage's task with its input digests; returns its final Prefect state.

    With `key` (a cache record found before the flow), the stage's stand-in task is called instead.
    A remake (the cached result's artifacts were changed on disk) is a second task run of the same
    stage; its name, `<stage>-remake`, tells the two apart in the UI's task graph.
    """
    active = stage == "sample" and config.sampling.strategy == "active"  # rounds, not one draw
    if active:
        # imported only when rounds run: they load the learner and the simulator, which a cached
        # rerun must not (tests/flows/test_cached_path.py)
        from tasks.active import active_sample

        chosen = active_sample
    else:
        real = key is None or force or remake
        chosen = stage_task(stage) if real else cached_stage_task(stage, key or "", fallback)
    task = configured(chosen, exp_dir, force)
    if remake:
        task = task.with_options(task_run_name=f"{stage}-remake")
    return task(config, str(exp_dir), inputs, return_state=True)
