"""The sweep's worker on its own: trial seeds, row and trace paths, one job's rows, exiting with the parent.

Known answers for each rule of `capreq.sim._worker` that a one-line bug would change (mutation
testing, docs/development.md).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from capreq.config import ExperimentConfig, TaskConfig, parse_config
from capreq.io import object_digest
from capreq.sim import _worker as worker
from capreq.sim._evaluators import CommandEvaluator
from capreq.sim._worker import CRASH_PREFIX, init_worker, row_path, run_job, trace_rel, trial_seed
from capreq.trials.trace import read_trial_metadata
from tests.sim.test_sweep import raw_config


def halves(task: TaskConfig, team: dict[str, int], seed: int) -> float | None:
    """An evaluator: 10 s per agent of type a, not completed without one; fails on three agents."""
    if sum(team.values()) == 3:
        raise RuntimeError("boom")
    return 10.0 * team["a"] if team["a"] else None


def test_trial_seeds_are_pinned_and_use_every_bit_of_the_base_seed() -> None:
    assert trial_seed(0, "look", "1-0", 0) == 1530133854673364100
    assert trial_seed(3, "grab", "0-1", 7) == 1117832699582995991
    assert trial_seed(2**40 + 3, "grab", "0-1", 7) == 334403005787308085
    base = 2**33 + 2**32 + 5
    seeds = {trial_seed(b, "look", "1-0", 0) for b in (5, base, base - 2**32, base + 2**34, base + 2**63)}
    assert len(seeds) == 5
    assert trial_seed(0, "look", "1-0", 1) != trial_seed(0, "look", "1-0", 0)
    assert trial_seed(0, "look", "0-1", 0) != trial_seed(0, "look", "1-0", 0)
    assert trial_seed(0, "lookk", "1-0", 0) != trial_seed(0, "look", "1-0", 0)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**64 - 1), st.text(max_size=5), st.integers(0, 10**6))
def test_a_trial_seed_is_the_seed_sequence_of_its_five_words_below_two_to_the_63(
    base: int, task: str, trial: int
) -> None:
    import zlib

    words = [base & 0xFFFFFFFF, base >> 32 & 0xFFFFFFFF, zlib.crc32(task.encode()), zlib.crc32(b"2-1"), trial]
    high, low = np.random.SeedSequence(words).generate_state(2, dtype=np.uint32)
    seed = trial_seed(base, task, "2-1", trial)
    assert seed == (int(high) << 31) ^ int(low)
    assert 0 <= seed < 2**63


def test_rows_and_traces_live_under_task_team_and_trial(tmp_path: Path) -> None:
    assert row_path(tmp_path, "look", "1-0", 3) == tmp_path / "trials.d" / "look" / "1-0" / "3.json"
    assert trace_rel("look", "1-0", 3) == "traces/look/1-0/3.mcap"


def test_a_process_is_alive_until_it_has_gone(monkeypatch) -> None:
    import os

    assert worker._alive(os.getpid())
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    assert not worker._alive(gone.pid)

    def refuse(pid: int, signal: int) -> None:
        raise PermissionError

    monkeypatch.setattr(worker.os, "kill", refuse)
    assert worker._alive(12345)  # someone else's process exists


class Exited(Exception):
    """Stands in for os._exit in the tests of the parent watch."""


def _watch(monkeypatch, ppids: list[int], alive: list[bool]) -> tuple[int, list[float]]:
    """Run _exit_with_parent(parent=7, spawner=3) over scripted polls: (exit code, sleeps)."""
    sleeps: list[float] = []
    ppid, live = iter(ppids), iter(alive)

    def exit_now(code: int) -> None:
        raise Exited(code)

    monkeypatch.setattr(worker.time, "sleep", sleeps.append)
    monkeypatch.setattr(worker.os, "getppid", lambda: next(ppid))
    monkeypatch.setattr(worker.os, "_exit", exit_now)
    monkeypatch.setattr(worker, "_alive", lambda pid: pid == 7 and next(live))
    with pytest.raises(Exited) as caught:
        worker._exit_with_parent(7, 3)
    return caught.value.args[0], sleeps


def test_a_worker_exits_once_the_sweep_is_gone_or_it_was_handed_to_another_parent(monkeypatch) -> None:
    code, sleeps = _watch(monkeypatch, [3, 3, 3], [True, True, False])
    assert code == 1 and sleeps == [0.5, 0.5, 0.5]
    code, sleeps = _watch(monkeypatch, [3, 1], [True, True])
    assert code == 1 and sleeps == [0.5, 0.5]


def _config(**sim: object) -> ExperimentConfig:
    return parse_config(raw_config(**sim))


def test_init_worker_keeps_the_config_folder_digest_and_evaluator(tmp_path: Path, monkeypatch) -> None:
    started: list[tuple] = []

    class Thread:
        def __init__(self, target, args, daemon) -> None:
            started.append((target, args, daemon))

        def start(self) -> None:
            started.append(("started",))

    monkeypatch.setattr(worker.threading, "Thread", Thread)
    dump = _config(evaluator_timeout_s=7.5).model_dump(mode="json")
    init_worker(dump, str(tmp_path), "d1", True, "cmd: echo 1")
    assert started == []
    state = worker._WORKER
    assert isinstance(state["config"], ExperimentConfig) and state["config"].seed == 3
    assert state["out_dir"] == tmp_path and state["digest"] == "d1" and state["log"] is True
    assert state["config_digest"] == object_digest(dump)
    assert state["evaluator"] == CommandEvaluator("echo 1", 7.5)
    init_worker(dump, str(tmp_path), "d2", False, halves, parent=4242)
    assert state["evaluator"] is halves and state["digest"] == "d2" and state["log"] is False
    import os

    assert started == [(worker._exit_with_parent, (4242, os.getppid()), True), ("started",)]


def test_a_job_writes_one_row_per_trial_with_its_seed(tmp_path: Path) -> None:
    config = _config()
    init_worker(config.model_dump(mode="json"), str(tmp_path), "dig", False, halves)
    before = time.perf_counter()
    rows = run_job("look", (2, 0), [3, 5])
    spent = time.perf_counter() - before
    assert [r["trial"] for r in rows] == [3, 5]
    first = rows[0]
    wall = first.pop("wall_s")
    assert type(wall) is float and 0 <= wall <= spent + 1e-4 and round(wall, 4) == wall
    assert first == {
        "task": "look",
        "team_id": "2-0",
        "counts": [2, 0],
        "trial": 3,
        "seed": trial_seed(3, "look", "2-0", 3),
        "completion_s": 20.0,
        "completed": True,
        "failure": "",
        "trace": "",
        "digest": "dig",
    }
    stored = json.loads(row_path(tmp_path, "look", "2-0", 5).read_text())
    assert stored == rows[1] and stored["seed"] == trial_seed(3, "look", "2-0", 5)
    missed = run_job("grab", (0, 1), [0])[0]
    assert missed["completion_s"] is None and missed["completed"] is False
    assert missed["failure"] == "evaluator: not completed"


def _deep(seed: int) -> float:
    raise ValueError(f"deep {seed % 1}")


def nested(task: TaskConfig, team: dict[str, int], seed: int) -> float:
    """An evaluator whose crash comes from a function it calls."""
    return 1.0 + _deep(seed)


def test_a_crashing_trial_is_a_row_naming_the_error_and_the_line_that_raised(tmp_path: Path) -> None:
    init_worker(_config().model_dump(mode="json"), str(tmp_path), "dig", False, halves)
    row = run_job("look", (2, 1), [0])[0]
    assert row["completed"] is False and row["completion_s"] is None and row["trace"] == ""
    assert row["failure"] == CRASH_PREFIX + 'RuntimeError: boom (raise RuntimeError("boom"))'
    assert json.loads(row_path(tmp_path, "look", "2-1", 0).read_text())["failure"] == row["failure"]
    # raised deeper down: still the raising line, not the ^^^ markers Python prints under a call
    init_worker(_config().model_dump(mode="json"), str(tmp_path), "dig", False, nested)
    row = run_job("look", (1, 0), [0])[0]
    assert row["failure"] == CRASH_PREFIX + 'ValueError: deep 0 (raise ValueError(f"deep {seed % 1}"))'
    # code without a source file: no line to show
    scope: dict = {}
    exec(compile("def blind(task, team, seed):\n    raise KeyError('x')\n", "<none>", "exec"), scope)
    init_worker(_config().model_dump(mode="json"), str(tmp_path), "dig", False, scope["blind"])
    assert run_job("look", (1, 0), [1])[0]["failure"] == CRASH_PREFIX + "KeyError: 'x'"


def test_a_simulated_trial_writes_its_trace_with_the_digests(tmp_path: Path) -> None:
    config = _config()
    dump = config.model_dump(mode="json")
    init_worker(dump, str(tmp_path), "simdig", True, None)
    row = run_job("look", (1, 0), [1])[0]
    assert row["trace"] == "traces/look/1-0/1.mcap" and row["completed"] and row["failure"] == ""
    assert math.isfinite(row["completion_s"]) and row["completion_s"] > 0
    meta = read_trial_metadata(tmp_path / row["trace"])
    assert meta["experiment"] == "tiny" and meta["sim_digest"] == "simdig" and meta["trial"] == "1"
    assert meta["config_digest"] == object_digest(dump)
    init_worker(dump, str(tmp_path / "quiet"), "simdig", False, None)
    quiet = run_job("look", (1, 0), [1])[0]
    assert quiet["trace"] == "" and quiet["completion_s"] == row["completion_s"]
    assert not (tmp_path / "quiet" / "traces").exists()


def test_a_simulated_non_finite_or_failed_time_is_not_completed(tmp_path: Path, monkeypatch) -> None:
    outcomes = iter(
        [
            SimpleNamespace(completed=True, completion_s=math.inf, failure=None),
            SimpleNamespace(completed=False, completion_s=4.0, failure="time cap"),
        ]
    )
    monkeypatch.setattr(worker, "simulate_trial", lambda *args: next(outcomes))
    init_worker(_config().model_dump(mode="json"), str(tmp_path), "d", False, None)
    infinite, capped = run_job("look", (1, 0), [0, 1])
    assert infinite["completion_s"] is None and not infinite["completed"] and infinite["failure"] == ""
    assert capped["completion_s"] is None and capped["failure"] == "time cap"
