"""The sweep's rounds on their own: the steps a team runs, which stored trials its resume reuses, the pool.

Known answers for each rule of `capreq.sim._rounds` that a one-line bug would change (mutation
testing, docs/development.md). The evaluator is a plain function and the pool a stand-in that runs
each job at once, so the order of submissions is exact and no process starts.
"""

from __future__ import annotations

import json
import logging
import os
from concurrent.futures import Future
from pathlib import Path
from typing import ClassVar

import pytest

from capreq.config import ExperimentConfig, TaskConfig, parse_config
from capreq.sim import _rounds as rounds
from capreq.sim._rounds import JOB_TRIALS, Sweep, TeamState, execute
from capreq.sim._worker import init_worker, row_path, run_job
from tests.sim.test_sweep import raw_config


def timed(task: TaskConfig, team: dict[str, int], seed: int) -> float | None:
    """An evaluator: 10 s per agent of type a (the threshold is 60 s), not completed without one."""
    return 10.0 * team["a"] if team["a"] else None


def _config(mode: str = "curtail", trials: int = 5) -> ExperimentConfig:
    raw = raw_config(trials=trials, evaluator=f"{__name__}:timed")
    raw["labeling"] = {"sequential": mode}
    return parse_config(raw)


def _sweep(tmp_path: Path, mode: str = "curtail", trials: int = 5, log: bool = False) -> Sweep:
    config = _config(mode, trials)
    init_worker(config.model_dump(mode="json"), str(tmp_path), "dig", log, timed)
    return Sweep(config, tmp_path, "dig", log)


def _run_team(sweep: Sweep, state: TeamState) -> list[list[int]]:
    """Advance one team in-process until it is finished: the trials of each job it asked for."""
    jobs = []
    _, job = sweep.advance(state)
    while job is not None:
        jobs.append(job[2])
        for row in run_job(*job):
            sweep.record(state, row)
        _, job = sweep.advance(state)
    return jobs


def test_a_fixed_sweep_runs_every_trial_in_one_job(tmp_path: Path) -> None:
    sweep = _sweep(tmp_path, "none", 3)
    state = TeamState("look", "0-1", (0, 1))
    reused, job = sweep.advance(state)
    assert reused == [] and job == ("look", (0, 1), [0, 1, 2]) and state.step_end == 3
    assert sweep.thresholds == {} and sweep.finished == []
    rows = run_job(*job)
    for row in reversed(rows):
        assert not sweep.done_with_step(state)
        sweep.record(state, row)
    assert sweep.done_with_step(state)
    assert sweep.advance(state) == ([], None)
    assert sweep.finished == [state] and [r["trial"] for r in state.rows] == [0, 1, 2]  # sorted back


def test_a_job_holds_at_most_job_trials_trials(tmp_path: Path) -> None:
    sweep = _sweep(tmp_path, "none", 100)
    _, job = sweep.advance(TeamState("look", "1-0", (1, 0)))
    assert job is not None and job[2] == list(range(JOB_TRIALS)) and JOB_TRIALS == 64


def test_curtail_runs_the_fewest_trials_that_could_decide_counting_a_time_at_the_threshold(
    tmp_path: Path,
) -> None:
    sweep = _sweep(tmp_path)  # 4 of 5 needed: 2 trials first, then 2 more if both met the threshold
    assert sweep.thresholds == {"look": 60.0, "grab": 60.0}
    at_threshold = TeamState("look", "6-0", (6, 0))  # 60 s: met
    assert _run_team(sweep, at_threshold) == [[0, 1], [2, 3]] and at_threshold.n_success == 4
    over = TeamState("look", "7-0", (7, 0))  # 70 s: missed, decided after two
    assert _run_team(sweep, over) == [[0, 1]] and over.n_success == 0
    never = TeamState("look", "0-1", (0, 1))  # not completed: missed
    assert _run_team(sweep, never) == [[0, 1]] and never.n_success == 0
    assert sweep.finished == [at_threshold, over, never]


def test_the_resume_reuses_stored_trials_and_runs_only_the_missing_ones(tmp_path: Path) -> None:
    first = _sweep(tmp_path, "none", 4)
    _run_team(first, TeamState("look", "1-0", (1, 0)))
    row_path(tmp_path, "look", "1-0", 1).unlink()
    again = Sweep(first.config, tmp_path, "dig", False)
    state = TeamState("look", "1-0", (1, 0))
    reused, job = again.advance(state)
    assert [r["trial"] for r in reused] == [0, 2, 3] and job == ("look", (1, 0), [1])
    assert state.n_success == 3
    for row in run_job(*job):
        again.record(state, row)
    assert again.advance(state) == ([], None) and [r["trial"] for r in state.rows] == [0, 1, 2, 3]


def test_reused_successes_count_towards_the_next_step(tmp_path: Path) -> None:
    _run_team(_sweep(tmp_path, "curtail"), TeamState("look", "1-0", (1, 0)))  # stores trials 0-3
    row_path(tmp_path, "look", "1-0", 3).unlink()
    again = Sweep(_config(), tmp_path, "dig", False)
    state = TeamState("look", "1-0", (1, 0))
    reused, job = again.advance(state)  # 0, 1 reused; of the next step, 2 reused and 3 to run
    assert [r["trial"] for r in reused] == [0, 1, 2] and job == ("look", (1, 0), [3])


def test_start_reuses_each_teams_rows_and_keeps_its_first_job_for_advance(tmp_path: Path) -> None:
    sweep = _sweep(tmp_path, "none", 2)
    done = TeamState("look", "1-0", (1, 0))
    _run_team(sweep, done)
    fresh = Sweep(sweep.config, tmp_path, "dig", False)
    stored, missing = TeamState("look", "1-0", (1, 0)), TeamState("look", "2-0", (2, 0))
    reused, open_teams = fresh.start(iter([stored, missing]))
    assert reused == 2 and open_teams == [missing] and fresh.finished == [stored]
    assert missing.next_job == ("look", (2, 0), [0, 1])
    assert fresh.advance(missing) == ([], ("look", (2, 0), [0, 1])) and missing.next_job is None


def test_a_stored_row_is_reused_only_if_whole_current_and_not_a_crash(tmp_path: Path) -> None:
    sweep = _sweep(tmp_path, "none", 1)
    _run_team(sweep, TeamState("look", "1-0", (1, 0)))
    path = row_path(tmp_path, "look", "1-0", 0)
    row = json.loads(path.read_text())
    assert rounds._reusable(tmp_path, "look", "1-0", 0, "dig", False) == row
    assert rounds._reusable(tmp_path, "look", "1-0", 1, "dig", False) is None  # never ran
    assert rounds._reusable(tmp_path, "look", "1-0", 0, "other", False) is None  # another digest
    assert rounds._reusable(tmp_path, "look", "1-0", 0, "dig", True) is None  # a trace is wanted
    path.write_text(json.dumps({**row, "failure": "crash: RuntimeError: x"}))
    assert rounds._reusable(tmp_path, "look", "1-0", 0, "dig", False) is None
    path.write_text(json.dumps({**row, "failure": "time cap: crash: later"}))
    assert rounds._reusable(tmp_path, "look", "1-0", 0, "dig", False) is not None
    path.write_text("{ torn")
    assert rounds._reusable(tmp_path, "look", "1-0", 0, "dig", False) is None
    path.unlink()
    path.mkdir()  # unreadable as a file
    assert rounds._reusable(tmp_path, "look", "1-0", 0, "dig", False) is None


def test_a_logged_row_is_reused_only_with_its_whole_trace(tmp_path: Path) -> None:
    config = parse_config(raw_config(trials=1, log_traces=True))
    init_worker(config.model_dump(mode="json"), str(tmp_path), "dig", True, None)
    row = run_job("look", (1, 0), [0])[0]
    trace = tmp_path / row["trace"]
    assert rounds._trace_is_whole(trace) and not rounds._trace_is_whole(tmp_path / "missing.mcap")
    assert rounds._reusable(tmp_path, "look", "1-0", 0, "dig", True) == row
    whole = trace.read_bytes()
    trace.write_bytes(whole[: len(whole) // 2])
    assert not rounds._trace_is_whole(trace)
    assert rounds._reusable(tmp_path, "look", "1-0", 0, "dig", True) is None
    assert rounds._reusable(tmp_path, "look", "1-0", 0, "dig", False) == row


def test_a_teams_first_advance_removes_only_its_own_stale_temporaries(tmp_path: Path) -> None:
    mine = [tmp_path / "traces/look/1-0/.0.mcap.ab.tmp", tmp_path / "trials.d/look/1-0/.0.json.cd.tmp"]
    kept = [tmp_path / "traces/look/2-0/.0.mcap.ef.tmp", tmp_path / "trials.d/look/1-0/0.json.tmp"]
    for path in mine + kept:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("half")
    sweep = _sweep(tmp_path, "none", 1)
    state = TeamState("look", "1-0", (1, 0))
    sweep.advance(state)
    assert not any(p.exists() for p in mine) and all(p.exists() for p in kept)
    mine[0].write_text("half")
    for row in run_job("look", (1, 0), [0]):
        sweep.record(state, row)
    sweep.advance(state)  # not the first advance: leaves the folder alone
    assert mine[0].exists()


class Pool:
    """Stands in for the process pool: runs each job when submitted, logs what happened."""

    made: ClassVar[list[dict]] = []
    log: ClassVar[list[object]] = []

    def __init__(self, **kwargs: object) -> None:
        Pool.made.append(kwargs)

    def __enter__(self) -> Pool:
        return self

    def __exit__(self, *exc: object) -> None:
        Pool.log.append("closed")

    def submit(self, fn, *args):
        Pool.log.append((args[0], args[1], tuple(args[2])))
        future: Future = Future()
        future.set_result(fn(*args))
        return future


@pytest.fixture
def pool(monkeypatch: pytest.MonkeyPatch) -> type[Pool]:
    Pool.made, Pool.log = [], []
    real_wait = rounds.wait

    def logged_wait(futures, return_when):
        Pool.log.append(f"wait {len(futures)}")
        return real_wait(futures, return_when=return_when)

    monkeypatch.setattr(rounds, "ProcessPoolExecutor", Pool)
    monkeypatch.setattr(rounds, "wait", logged_wait)
    monkeypatch.setattr(rounds, "available_cores", lambda: 4)
    return Pool


def _states(*teams: tuple[int, int]) -> list[TeamState]:
    return [TeamState("look", f"{a}-{b}", (a, b)) for a, b in teams]


def test_the_pool_keeps_at_most_four_jobs_per_worker_in_flight(tmp_path: Path, pool: type[Pool]) -> None:
    sweep = _sweep(tmp_path)
    teams = _states(*[(a, 0) for a in range(1, 11)])  # ten teams that each need two steps
    rows = list(execute(sweep.config, sweep, iter(teams), f"{__name__}:timed", 2))
    assert len(pool.made) == 1 and pool.made[0]["max_workers"] == 2
    assert pool.made[0]["initializer"] is init_worker
    initargs = pool.made[0]["initargs"]
    assert initargs[1:] == (str(tmp_path), "dig", False, f"{__name__}:timed", os.getpid())
    assert initargs[0] == sweep.config.model_dump(mode="json")
    assert pool.log[:9] == [("look", (a, 0), (0, 1)) for a in range(1, 9)] + ["wait 8"]
    assert pool.log[-1] == "closed"
    # teams 1-5 and 6 (60 s) meet the threshold and take a second step; 7-10 are decided after one
    assert len(rows) == 6 * 4 + 4 * 2 and len(sweep.finished) == 10


def test_a_pool_of_one_job_in_flight_finishes_each_step_before_the_next(
    tmp_path: Path, pool: type[Pool]
) -> None:
    sweep = _sweep(tmp_path)
    teams = iter(_states((1, 0), (7, 0)))
    rows = list(rounds._pool_rounds(Pool(), sweep, teams, 1))
    assert pool.log == [
        ("look", (1, 0), (0, 1)),
        "wait 1",
        ("look", (1, 0), (2, 3)),
        "wait 1",
        ("look", (7, 0), (0, 1)),
        "wait 1",
    ]
    assert [(r["team_id"], r["trial"]) for r in rows] == [("1-0", t) for t in range(4)] + [
        ("7-0", 0),
        ("7-0", 1),
    ]


def test_the_pool_yields_reused_rows_and_asks_only_for_the_rest(tmp_path: Path, pool: type[Pool]) -> None:
    sweep = _sweep(tmp_path, "none", 3)
    _run_team(sweep, TeamState("look", "1-0", (1, 0)))
    _run_team(sweep, TeamState("look", "2-0", (2, 0)))
    row_path(tmp_path, "look", "2-0", 2).unlink()
    again = Sweep(sweep.config, tmp_path, "dig", False)
    rows = list(rounds._pool_rounds(Pool(), again, iter(_states((1, 0), (2, 0))), 4))
    assert [(r["team_id"], r["trial"]) for r in rows] == [
        ("1-0", 0),
        ("1-0", 1),
        ("1-0", 2),
        ("2-0", 0),
        ("2-0", 1),
        ("2-0", 2),
    ]
    assert [entry for entry in pool.log if isinstance(entry, tuple)] == [("look", (2, 0), (2,))]
    assert [len(s.rows) for s in again.finished] == [3, 3]


def test_one_worker_or_an_unpicklable_evaluator_runs_in_process(tmp_path: Path, pool: type[Pool]) -> None:
    sweep = _sweep(tmp_path, "none", 2)
    rows = list(execute(sweep.config, sweep, iter(_states((1, 0))), f"{__name__}:timed", 1))
    assert len(rows) == 2 and pool.made == []
    local = lambda task, team, seed: 5.0  # noqa: E731 - a lambda does not pickle
    again = Sweep(sweep.config, tmp_path / "local", "dig", False)
    rows = list(execute(sweep.config, again, iter(_states((2, 0))), local, 3))
    assert [r["completion_s"] for r in rows] == [5.0, 5.0] and pool.made == []
    assert (tmp_path / "local" / "trials.d" / "look" / "2-0" / "1.json").exists()


def test_the_worker_count_defaults_to_the_configs(tmp_path: Path, pool: type[Pool]) -> None:
    sweep = _sweep(tmp_path, "none", 1)
    config = sweep.config.model_copy(update={"sim": sweep.config.sim.model_copy(update={"workers": 3})})
    list(execute(config, sweep, iter(_states((1, 0))), None, None))
    assert [made["max_workers"] for made in pool.made] == [3]
    list(execute(config, Sweep(config, tmp_path / "b", "dig", False), iter(_states((1, 0))), None, 9))
    assert [made["max_workers"] for made in pool.made] == [3, 4]  # capped at the 4 cores


def test_in_process_rounds_yield_reused_rows_then_each_run(tmp_path: Path) -> None:
    sweep = _sweep(tmp_path, "none", 3)
    _run_team(sweep, TeamState("look", "1-0", (1, 0)))
    row_path(tmp_path, "look", "1-0", 1).unlink()
    again = Sweep(sweep.config, tmp_path, "dig", False)
    rows = list(execute(sweep.config, again, iter(_states((1, 0), (3, 0))), timed, 1))
    assert [(r["team_id"], r["trial"]) for r in rows] == [("1-0", 0), ("1-0", 2), ("1-0", 1)] + [
        ("3-0", t) for t in range(3)
    ]
    assert [[r["trial"] for r in s.rows] for s in again.finished] == [[0, 1, 2], [0, 1, 2]]


def test_the_cores_are_the_affinity_else_the_cpu_count(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(rounds.os, "sched_getaffinity", lambda pid: {0, 2, 5}, raising=False)
    assert rounds.available_cores() == 3
    monkeypatch.setattr(rounds.os, "sched_getaffinity", lambda pid: set(), raising=False)
    assert rounds.available_cores() == 1
    monkeypatch.delattr(rounds.os, "sched_getaffinity", raising=False)
    monkeypatch.setattr(rounds.os, "cpu_count", lambda: 6)
    assert rounds.available_cores() == 6
    monkeypatch.setattr(rounds.os, "cpu_count", lambda: None)
    assert rounds.available_cores() == 1


def test_workers_up_to_the_cores_are_kept_and_more_are_capped(monkeypatch, caplog) -> None:
    monkeypatch.setattr(rounds, "available_cores", lambda: 3)
    with caplog.at_level(logging.WARNING, logger="capreq.sim._rounds"):
        assert [rounds.capped_workers(n) for n in (1, 3, 4)] == [1, 3, 3]
    assert [r.getMessage() for r in caplog.records] == [
        "sim.workers: 4 processes asked for, 3 cores here: running 3"
    ]


def test_an_evaluator_ships_to_workers_when_it_pickles() -> None:
    assert rounds._picklable(None) and rounds._picklable("cmd: echo 1") and rounds._picklable(timed)
    assert not rounds._picklable(lambda task, team, seed: 1.0)
