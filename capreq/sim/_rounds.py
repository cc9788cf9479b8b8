"""The sweep's rounds: per (task, team) the fewest trials that could decide it, reused or run, lazily.

Teams are started one by one as workers free up, and a team's next step is queued as soon as its last
returns, so the work in memory is bounded by the pool, whatever ``sim.trials`` or the team count is.
"""

from __future__ import annotations

import json
import logging
import math
import os
import pickle
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from capreq.artifacts import TRACES_DIR, TRIAL_ROWS_DIR
from capreq.config import ExperimentConfig
from capreq.errors import DataError
from capreq.io import read_json
from capreq.sim._worker import CRASH_PREFIX, init_worker, row_path, run_job
from capreq.trials import StoppingRule, task_thresholds
from capreq.trials.trace import read_trial_metadata

LOGGER = logging.getLogger(__name__)  # with no handler set up, Python prints a warning as one line
JOB_TRIALS = 64  # most trials of one team in one job: work is built lazily, whatever sim.trials is
PENDING_PER_WORKER = 4  # jobs in flight per worker process


@dataclass
class TeamState:
    """One (task, team)'s trials so far, in trial order, and the trials of its step in flight."""

    task: str
    team: str
    counts: tuple[int, ...]
    rows: list[dict] = field(default_factory=list)
    n_success: int = 0
    step_end: int = 0  # the trial numbers below this are done or in flight
    next_job: tuple | None = None  # found by `Sweep.start`, handed out by the next `advance`


class Sweep:
    """Rounds per team: run the fewest trials that could decide it, reuse stored rows, stop once decided.

    Trials are seeded by their number, so the outcome does not depend on the order teams run in;
    `trials_to_decide` never asks for a trial the sequential rule would have skipped.
    """

    def __init__(self, config: ExperimentConfig, out_dir: Path, digest: str, log: bool) -> None:
        self.config, self.out_dir, self.digest, self.log = config, out_dir, digest, log
        self.stopping = StoppingRule.from_config(config)
        self.thresholds = task_thresholds(config) if self.stopping.mode != "none" else {}
        self.finished: list[TeamState] = []

    def record(self, state: TeamState, row: dict) -> None:
        """Add a finished (run or reused) trial to its team."""
        state.rows.append(row)
        threshold = self.thresholds.get(state.task, math.inf)
        state.n_success += bool(row["completed"]) and float(row["completion_s"]) <= threshold

    def advance(self, state: TeamState) -> tuple[list[dict], tuple | None]:
        """(stored rows reused, the next job or None when the team is finished)."""
        if state.next_job is not None:
            job, state.next_job = state.next_job, None
            return [], job
        reused: list[dict] = []
        if not state.rows and state.step_end == 0:
            _remove_stale_temporaries(self.out_dir, state.task, state.team)
        while True:
            n = len(state.rows)
            step = min(self.stopping.trials_to_decide(state.n_success, n), JOB_TRIALS)
            if step == 0:
                state.rows.sort(key=lambda row: row["trial"])
                self.finished.append(state)
                return reused, None
            todo = []
            for trial in range(n, n + step):
                old = _reusable(self.out_dir, state.task, state.team, trial, self.digest, self.log)
                if old is None:
                    todo.append(trial)
                else:
                    self.record(state, old)
                    reused.append(old)
            state.step_end = n + step
            if todo:
                return reused, (state.task, state.counts, todo)

    def start(self, states: Iterator[TeamState]) -> tuple[int, list[TeamState]]:
        """Reuse every team's stored rows up to its first missing trial: (rows reused, teams with work).

        One probe per team beyond its stored rows, so this costs what is on disk, not ``sim.trials``;
        the progress then starts at what a killed run had finished.
        """
        reused, open_teams = 0, []
        for state in states:
            rows, state.next_job = self.advance(state)
            reused += len(rows)
            if state.next_job is not None:
                open_teams.append(state)
        return reused, open_teams

    def done_with_step(self, state: TeamState) -> bool:
        """Whether every trial of the team's current step has come back."""
        return len(state.rows) >= state.step_end


def _remove_stale_temporaries(out_dir: Path, task: str, team: str) -> None:
    """Delete temporaries a killed run left in this team's folders (only this team: batches share out_dir)."""
    for folder in (out_dir / TRACES_DIR / task / team, out_dir / TRIAL_ROWS_DIR / task / team):
        if folder.is_dir():
            for stale in folder.glob(".*.tmp"):
                stale.unlink(missing_ok=True)


def _trace_is_whole(path: Path) -> bool:
    """Whether an MCAP opens with its summary and capreq metadata (a kill can truncate one)."""
    try:
        read_trial_metadata(path)
    except DataError:
        return False
    return True


def _reusable(out_dir: Path, task: str, team: str, trial: int, digest: str, log: bool) -> dict | None:
    """The stored row of a trial if it is still valid for this sweep (digest, whole trace, not a crash)."""
    path = row_path(out_dir, task, team, trial)
    if not path.exists():
        return None
    try:
        row = read_json(path)
    except (json.JSONDecodeError, OSError, DataError):
        return None  # a torn or foreign file: run the trial again
    if row.get("digest") != digest or str(row.get("failure", "")).startswith(CRASH_PREFIX):
        return None
    if log and not (row.get("trace") and _trace_is_whole(out_dir / row["trace"])):
        return None
    return row


def execute(
    config: ExperimentConfig, sweep: Sweep, states: Iterator[TeamState], spec: Any, workers: int | None
) -> Iterator[dict]:
    """Every trial row (reused or run), teams started lazily; in-process or on a process pool."""
    workers = capped_workers(config.sim.workers if workers is None else workers)
    args = (config.model_dump(mode="json"), str(sweep.out_dir), sweep.digest, sweep.log, spec)
    if workers <= 1 or not _picklable(spec):
        init_worker(*args)
        for state in states:
            reused, job = sweep.advance(state)
            yield from reused
            while job is not None:
                for row in run_job(*job):
                    sweep.record(state, row)
                    yield row
                reused, job = sweep.advance(state)
                yield from reused
        return
    with ProcessPoolExecutor(
        max_workers=workers, initializer=init_worker, initargs=(*args, os.getpid())
    ) as pool:
        yield from _pool_rounds(pool, sweep, states, PENDING_PER_WORKER * workers)


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS tells it, else all)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def capped_workers(workers: int) -> int:
    """`workers`, at most one per available core; a lower count is noted in one line (a warning).

    More processes than cores only share them: each trial runs no faster, and every process costs
    its start-up and memory.

    Examples
    --------
    >>> capped_workers(1)
    1
    >>> capped_workers(10_000) == available_cores()
    True
    """
    cores = available_cores()
    if workers <= cores:
        return workers
    LOGGER.warning("sim.workers: %d processes asked for, %d cores here: running %d", workers, cores, cores)
    return cores


def _pool_rounds(
    pool: ProcessPoolExecutor, sweep: Sweep, states: Iterator[TeamState], limit: int
) -> Iterator[dict]:
    """Keep at most `limit` jobs in flight; a team's next step is submitted as soon as its last returns."""
    pending: dict[Future, TeamState] = {}
    exhausted = False
    while True:
        while not exhausted and len(pending) < limit:
            state = next(states, None)
            if state is None:
                exhausted = True
                break
            reused, job = sweep.advance(state)
            yield from reused
            if job is not None:
                pending[pool.submit(run_job, *job)] = state
        if not pending:
            return
        finished, _ = wait(pending, return_when=FIRST_COMPLETED)
        for future in finished:
            state = pending.pop(future)
            for row in future.result():
                sweep.record(state, row)
                yield row
            if sweep.done_with_step(state):
                reused, job = sweep.advance(state)
                yield from reused
                if job is not None:
                    pending[pool.submit(run_job, *job)] = state


def _picklable(spec: Any) -> bool:
    """Whether an evaluator can be shipped to worker processes."""
    if spec is None or isinstance(spec, str):
        return True
    try:
        pickle.dumps(spec)
    except Exception:
        return False
    return True
