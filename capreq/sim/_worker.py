"""The worker side of the sweep: per-process state, one job's trials, and exiting with the parent.

Each finished trial writes its row (and MCAP) atomically where `row_path` and `trace_rel` say, so a
killed sweep loses no finished trial (see capreq.sim._sweep).
"""

from __future__ import annotations

import math
import os
import threading
import time
import traceback
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from capreq.artifacts import TRACES_DIR, TRIAL_ROWS_DIR
from capreq.config import ExperimentConfig, TaskConfig
from capreq.io import object_digest, write_json
from capreq.sim._engine import simulate_trial
from capreq.sim._evaluators import check_time, load_evaluator
from capreq.space import team_id as make_team_id
from capreq.trials.trace import write_trial_mcap

CRASH_PREFIX = "crash: "  # starts the failure of a trial that raised (such rows are rerun on resume)
PARENT_POLL_S = 0.5  # how often a pool worker checks that its parent is alive


def trial_seed(base_seed: int, task: str, team_id: str, trial: int) -> int:
    """Stable per-trial seed from (base seed, task, team, trial): same inputs, same seed, any machine.

    Parameters
    ----------
    base_seed : int
        The experiment's seed.
    task : str
        The task's name.
    team_id : str
        The team's id, e.g. "0-1-0-2-1".
    trial : int
        The trial's number.

    Returns
    -------
    int
        A non-negative seed below 2**63 (from numpy's SeedSequence).

    Examples
    --------
    >>> trial_seed(0, "look", "1-0", 0)
    1530133854673364100
    >>> trial_seed(0, "look", "1-0", 1) == trial_seed(0, "look", "1-0", 1)
    True
    """
    words = [
        int(base_seed) & 0xFFFFFFFF,
        (int(base_seed) >> 32) & 0xFFFFFFFF,
        zlib.crc32(task.encode()),
        zlib.crc32(team_id.encode()),
        int(trial),
    ]
    state = np.random.SeedSequence(words).generate_state(2, dtype=np.uint32)
    return int((int(state[0]) << 31) ^ int(state[1]))


def row_path(out_dir: Path, task: str, team: str, trial: int) -> Path:
    """Where one trial's result row lives."""
    return out_dir / TRIAL_ROWS_DIR / task / team / f"{trial}.json"


def trace_rel(task: str, team: str, trial: int) -> str:
    """One trial's MCAP path, relative to out_dir."""
    return f"{TRACES_DIR}/{task}/{team}/{trial}.mcap"


_WORKER: dict[str, Any] = {}


def _exit_with_parent(parent: int, spawner: int) -> None:
    """Poll until the sweep's process (or the process that forked this one) has gone, then exit."""
    while True:
        time.sleep(PARENT_POLL_S)
        if os.getppid() != spawner or not _alive(parent):
            os._exit(1)


def _alive(pid: int) -> bool:
    """Whether a process exists (signal 0 checks without sending anything)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def init_worker(
    config_dump: dict, out_dir: str, digest: str, log: bool, spec: Any, parent: int | None = None
) -> None:
    """Per-process state: the config, output folder, and the evaluator (built once per process).

    In a pool worker (`parent` given) a daemon thread ends the process once its parent is gone, so a
    ``kill -9`` of the sweep's process leaves no idle workers behind.
    """
    if parent is not None:
        threading.Thread(target=_exit_with_parent, args=(parent, os.getppid()), daemon=True).start()
    config = ExperimentConfig.model_validate(config_dump)
    evaluator = load_evaluator(spec, config.sim.evaluator_timeout_s) if isinstance(spec, str) else spec
    _WORKER.update(
        config=config,
        out_dir=Path(out_dir),
        digest=digest,
        log=log,
        evaluator=evaluator,
        config_digest=object_digest(config_dump),
    )


def run_job(task_name: str, counts: tuple[int, ...], trials: list[int]) -> list[dict]:
    """Run some trials of one (task, team) and write each row (and MCAP) as it finishes."""
    config: ExperimentConfig = _WORKER["config"]
    task = config.task(task_name)
    team = make_team_id(counts)
    rows = []
    for trial in trials:
        seed = trial_seed(config.seed, task_name, team, trial)
        start = time.perf_counter()
        try:
            completion, failure, trace = _one_trial(config, task, counts, trial, seed)
        except Exception as exc:  # a crashing trial is a result, the sweep goes on
            completion, trace = None, ""
            failure = f"{CRASH_PREFIX}{type(exc).__name__}: {exc}" + _raising_line(exc)
        row = {
            "task": task_name,
            "team_id": team,
            "counts": list(counts),
            "trial": trial,
            "seed": seed,
            "completion_s": completion,
            "completed": completion is not None,
            "failure": failure,
            "trace": trace,
            "digest": _WORKER["digest"],
            "wall_s": round(time.perf_counter() - start, 4),
        }
        write_json(row, row_path(_WORKER["out_dir"], task_name, team, trial))
        rows.append(row)
    return rows


def _raising_line(exc: BaseException) -> str:
    """The source line that raised, as " (line)", or "" when its source is unknown.

    Read from the traceback's frames, not its text: Python >= 3.11 prints ``^^^`` markers under a
    line that calls deeper code, and the text's second-last line would then be those markers.
    """
    frames = traceback.extract_tb(exc.__traceback__)
    line = frames[-1].line if frames else None
    return f" ({line.strip()})" if line else ""


def _one_trial(
    config: ExperimentConfig, task: TaskConfig, counts: tuple[int, ...], trial: int, seed: int
) -> tuple[float | None, str, str]:
    """(completion_s or None, failure, trace) of one trial, by the evaluator or the simulator."""
    evaluator = _WORKER["evaluator"]
    if evaluator is not None:
        team = dict(zip(config.agent_type_names, (int(c) for c in counts), strict=True))
        completion = check_time(evaluator(task, team, seed))
        failure = "" if completion is not None else "evaluator: not completed"
        return completion, failure, ""

    record = simulate_trial(config.agent_types, task, counts, seed, config.sim, trial)
    trace = ""
    if _WORKER["log"]:
        trace = trace_rel(task.name, make_team_id(counts), trial)
        _write_trace(record, _WORKER["out_dir"] / trace, config)
    completion = float(record.completion_s) if record.completed else None
    if completion is not None and not math.isfinite(completion):
        completion = None
    return completion, record.failure or "", trace


def _write_trace(record: Any, path: Path, config: ExperimentConfig) -> None:
    """Write a trial's MCAP log (the digests say which simulator and config produced it)."""
    write_trial_mcap(
        record,
        path,
        {
            "experiment": config.experiment,
            "sim_digest": _WORKER["digest"],
            "config_digest": _WORKER["config_digest"],
        },
    )
