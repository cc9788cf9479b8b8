"""The simulate stage: seeds, resume, crashes, evaluator plug-ins and named errors."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from capreq.config import TaskConfig, parse_config
from capreq.errors import ConfigError, DataError
from capreq.pipeline import process_running
from capreq.sim import _sweep as sweep
from capreq.sim._evaluators import EvaluatorError, load_evaluator, parse_time
from capreq.sim._rounds import JOB_TRIALS
from capreq.sim._sweep import run_sweep
from capreq.sim._worker import trial_seed
from capreq.space import team_id

CALLS: list[tuple[str, str, int]] = []


def constant_eval(task: TaskConfig, team: dict[str, int], seed: int) -> float | None:
    """A user evaluator: 10 s per robot fewer than 5, else not completed."""
    CALLS.append((task.name, team_id(team.values()), seed))
    n = sum(team.values())
    return 50.0 - 10.0 * n if n < 5 else None


def crashing_eval(task: TaskConfig, team: dict[str, int], seed: int) -> float:
    """A user evaluator that crashes on teams with a second type."""
    if team["b"]:
        raise RuntimeError("boom")
    return 1.0


def raw_config(**sim) -> dict:
    """A tiny two-type, two-task config."""
    return {
        "experiment": "tiny",
        "seed": 3,
        "agent_types": [
            {"name": "a", "speed_mps": 0.5, "perception_range_m": 1.5},
            {
                "name": "b",
                "speed_mps": 0.5,
                "perception_range_m": 1.0,
                "manipulation": "light",
                "pick_time_s": {"light": 2.0},
            },
        ],
        "tasks": [
            {"name": "look", "kind": "explore", "threshold_s": 60},
            {"name": "grab", "kind": "pick_light", "threshold_s": 60, "allowed_types": ["b"]},
        ],
        "sim": {"trials": 2, "region_m": 3.0, "time_cap_s": 120, "workers": 1, **sim},
        "learning": {
            "capabilities": ["P"],
            "capability_mask": {"P": ["a", "b"]},
            "requirement_mask": {"look": ["P"]},
        },
    }


def teams_table(rows: list[tuple[str, tuple[int, int]]]) -> pd.DataFrame:
    """A teams table like the sample stage writes."""
    return pd.DataFrame([{"task": t, "team_id": team_id(c), "a": c[0], "b": c[1]} for t, c in rows])


TEAMS = teams_table([("look", (1, 0)), ("look", (1, 1)), ("grab", (0, 1))])


def test_trial_seed_is_stable_and_distinct() -> None:
    assert trial_seed(0, "look", "1-0", 0) == trial_seed(0, "look", "1-0", 0)
    seeds = {
        trial_seed(b, t, team, k)
        for b in (0, 1)
        for t in ("look", "grab")
        for team in ("1-0", "0-1")
        for k in range(3)
    }
    assert len(seeds) == 24 and all(0 <= s < 2**63 for s in seeds)
    assert trial_seed(0, "look", "1-0", 0) == 1530133854673364100  # pinned: same seed on any machine


def test_sweep_writes_rows_and_traces_then_resumes(tmp_path: Path) -> None:
    config = parse_config(raw_config(log_traces=True))
    calls: list[tuple[int, int]] = []
    trials = run_sweep(config, TEAMS, tmp_path, progress=lambda d, t: calls.append((d, t)))
    assert list(trials.columns) == [
        "task",
        "team_id",
        "a",
        "b",
        "trial",
        "seed",
        "completion_s",
        "completed",
        "failure",
        "trace",
    ]
    assert len(trials) == 6 and trials["completed"].all() and calls[-1] == (6, 6)
    assert list(trials["task"].unique()) == ["look", "grab"]  # config order
    for rel in trials["trace"]:
        assert (tmp_path / rel).stat().st_size > 0
    row = json.loads((tmp_path / "trials.d/look/1-1/0.json").read_text())
    assert row["seed"] == trial_seed(3, "look", "1-1", 0) and row["digest"]
    # A second run reruns nothing: plant a marker in one row and see it come back.
    path = tmp_path / "trials.d/grab/0-1/1.json"
    row = json.loads(path.read_text())
    row["completion_s"] = 12345.0
    path.write_text(json.dumps(row))
    again = run_sweep(config, TEAMS, tmp_path)
    assert again.loc[(again["task"] == "grab") & (again["trial"] == 1), "completion_s"].item() == 12345.0
    # Deleting a row reruns exactly that trial; changing the physics reruns everything.
    (tmp_path / "trials.d/look/1-0/0.json").unlink()
    pd.testing.assert_frame_equal(run_sweep(config, TEAMS, tmp_path).drop(index=4), again.drop(index=4))
    faster = parse_config(raw_config(log_traces=True, message_loss=0.5))
    redone = run_sweep(faster, TEAMS, tmp_path)
    assert 12345.0 not in redone["completion_s"].to_list()


def test_parallel_sweep_equals_serial(tmp_path: Path) -> None:
    config = parse_config(raw_config(log_traces=False))
    serial = run_sweep(config, TEAMS, tmp_path / "s", workers=1)
    parallel = run_sweep(config, TEAMS, tmp_path / "p", workers=2)
    pd.testing.assert_frame_equal(serial, parallel)
    assert (serial["trace"] == "").all()


def test_python_evaluator_replaces_the_simulator(tmp_path: Path) -> None:
    CALLS.clear()
    config = parse_config(raw_config(evaluator=f"{__name__}:constant_eval"))
    trials = run_sweep(config, TEAMS, tmp_path)
    assert trials["completion_s"].tolist() == [40.0, 40.0, 30.0, 30.0, 40.0, 40.0]
    assert (trials["trace"] == "").all() and not (tmp_path / "traces").exists()
    assert ("look", "1-1", trial_seed(3, "look", "1-1", 1)) in CALLS


def test_command_evaluator_prints_a_time(tmp_path: Path) -> None:
    script = tmp_path / "eval.py"
    script.write_text(
        "import sys\nteam = sys.argv[2]\nprint('log line')\n"
        "print('nan' if team == '0-1' else 7.5 + int(sys.argv[3]) % 2)\n"
    )
    spec = f"cmd: {sys.executable} {script} {{task}} {{team}} {{seed}}"
    config = parse_config(raw_config(evaluator=spec))
    trials = run_sweep(config, TEAMS, tmp_path / "out")
    grab = trials[trials["task"] == "grab"]
    assert not grab["completed"].any() and (grab["failure"] == "evaluator: not completed").all()
    look = trials[trials["task"] == "look"]
    assert set(look["completion_s"]) <= {7.5, 8.5} and look["completed"].all()


def test_crashing_evaluator_is_recorded_and_the_sweep_goes_on(tmp_path: Path) -> None:
    config = parse_config(raw_config(evaluator=f"{__name__}:crashing_eval"))
    trials = run_sweep(config, TEAMS, tmp_path)
    crashed = trials[trials["team_id"] != "1-0"]
    # a crash is a failed trial: under curtail (2 of 2 needed) the first one decides its team
    assert len(crashed) == 2 and not crashed["completed"].any()
    assert crashed["failure"].str.startswith("crash: RuntimeError: boom").all()
    assert trials.loc[trials["team_id"] == "1-0", "completed"].all()
    # Crashes are results but not final: a rerun tries them again.
    again = run_sweep(parse_config(raw_config(evaluator=f"{__name__}:constant_eval")), TEAMS, tmp_path)
    assert again["completed"].all()


def test_evaluator_spellings() -> None:
    with pytest.raises(ConfigError, match="neither"):
        load_evaluator("not a spec")
    with pytest.raises(ConfigError, match="cannot import"):
        load_evaluator("no_such_module_xyz:f")
    with pytest.raises(ConfigError, match="no callable"):
        load_evaluator(f"{__name__}:missing")
    assert parse_time(" 12.5 \n") == 12.5 and parse_time("nan") is None and parse_time("") is None
    with pytest.raises(EvaluatorError, match="negative"):
        parse_time("-1")
    with pytest.raises(EvaluatorError, match="not a completion time"):
        parse_time("fast")


def test_bad_evaluator_fails_before_any_trial(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot import"):
        run_sweep(parse_config(raw_config(evaluator="nope_mod:f")), TEAMS, tmp_path)
    assert not (tmp_path / "trials.d").exists()


@pytest.mark.parametrize(
    ("rows", "error", "match"),
    [
        (teams_table([("look", (1, 0)), ("fly", (1, 0))]), ConfigError, "row 1: unknown task 'fly'"),
        (teams_table([("grab", (1, 1))]), ConfigError, r"row 0: team 1-1 has \['a'\], which task 'grab'"),
        (teams_table([("look", (0, 0))]), DataError, "row 0"),
        (TEAMS.drop(columns="b"), DataError, r"missing column\(s\) \['b'\]"),
        (TEAMS.assign(team_id="9-9"), DataError, "does not match"),
    ],
)
def test_bad_teams_are_named_before_any_trial(
    tmp_path: Path, rows: pd.DataFrame, error: type, match: str
) -> None:
    with pytest.raises(error, match=match):
        run_sweep(parse_config(raw_config()), rows, tmp_path)
    assert not (tmp_path / "trials.d").exists()


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda r: r["agent_types"][0].update(manipulation="medium"), "agent_types.0.manipulation"),
        (lambda r: r["tasks"][0].update(kind="dance"), "tasks.0.kind"),
        (lambda r: r["tasks"][1].update(allowed_types=["robot_x"]), "unknown agent type 'robot_x'"),
        (lambda r: r["tasks"][0].pop("threshold_s"), "tasks.0.threshold_s"),
        (lambda r: r["tasks"][1].update(threshold_s=0), "tasks.1.threshold_s"),
        (lambda r: r["sim"].update(message_loss=1.5), "sim.message_loss"),
    ],
)
def test_bad_config_is_named(edit: Callable[[dict], None], match: str) -> None:
    raw = raw_config()
    edit(raw)
    with pytest.raises(ConfigError, match=match):
        parse_config(raw)


def test_torn_row_file_is_rerun(tmp_path: Path) -> None:
    config = parse_config(raw_config(log_traces=False))
    first = run_sweep(config, TEAMS, tmp_path)
    (tmp_path / "trials.d/look/1-0/1.json").write_text("{ torn")
    pd.testing.assert_frame_equal(run_sweep(config, TEAMS, tmp_path), first)
    assert np.isfinite(first["completion_s"]).all()
    stored = json.loads((tmp_path / "trials.d/look/1-0/1.json").read_text())
    assert sweep.sim_digest(config) == stored["digest"]


def seeded_eval(task: TaskConfig, team: dict[str, int], seed: int) -> float:
    """A user evaluator whose time comes from the seed: P(time <= 60) grows with the team's size."""
    CALLS.append((task.name, team_id(team.values()), seed))
    return float(seed % 100) * (1.0 - 0.15 * sum(team.values()))


MANY = teams_table([("look", (a, b)) for a in range(3) for b in range(3) if a + b])


def sequential_config(mode: str, trials: int = 5, **sim) -> object:
    """raw_config with a sequential mode and a seed-driven evaluator."""
    raw = raw_config(evaluator=f"{__name__}:seeded_eval", trials=trials, **sim)
    raw["labeling"] = {"sequential": mode}
    if trials <= 1000:
        return parse_config(raw)
    # Loading refuses this many trials (capreq.config.check_sizes); the sweep itself must stay lazy
    # whatever it is handed, so the test builds the config around that check.
    config = parse_config({**raw, "sim": {**raw["sim"], "trials": 5}})
    return config.model_copy(update={"sim": config.sim.model_copy(update={"trials": trials})})


def test_curtailed_sweep_stops_decided_teams_with_the_fixed_rules_labels(tmp_path: Path) -> None:
    from capreq.trials import label_trials

    fixed_config, curtail_config = sequential_config("none"), sequential_config("curtail")
    fixed = run_sweep(fixed_config, MANY, tmp_path / "fixed")
    CALLS.clear()
    curtailed = run_sweep(curtail_config, MANY, tmp_path / "curtail", workers=2)
    assert len(fixed) == 5 * len(MANY) and len(curtailed) < len(fixed)
    assert label_trials(fixed, fixed_config)["valid"].tolist() == (
        label_trials(curtailed, curtail_config)["valid"].tolist()
    )
    # each team's trials are its first ones, and no team ran a trial after its decision
    assert (curtailed.groupby("team_id")["trial"].agg(lambda t: list(t) == list(range(len(t))))).all()
    from capreq.trials import replay_sequential

    pd.testing.assert_frame_equal(
        replay_sequential(fixed, curtail_config).reset_index(drop=True), curtailed, check_dtype=False
    )
    # resuming a fixed sweep under curtail reuses every stored row: no evaluator call
    CALLS.clear()
    again = run_sweep(curtail_config, MANY, tmp_path / "fixed")
    assert CALLS == [] and again.equals(curtailed)


class StopSweep(Exception):
    """Raised by a progress callback to stop a sweep."""


def test_work_is_built_lazily_even_for_a_billion_trials(tmp_path: Path) -> None:
    config = sequential_config("none", trials=1_000_000_000)
    seen: list[tuple[int, int]] = []

    def progress(done: int, total: int) -> None:
        seen.append((done, total))
        if done >= 3:
            raise StopSweep

    with pytest.raises(StopSweep):
        run_sweep(config, MANY, tmp_path, workers=1, progress=progress)
    assert seen[-1] == (3, 1_000_000_000 * len(MANY))
    assert len(list((tmp_path / "trials.d").rglob("*.json"))) <= JOB_TRIALS  # one job ran
    # an SPRT needs only a few of the billion allowed trials to decide each team
    sprt = run_sweep(sequential_config("sprt", trials=1_000_000_000), MANY, tmp_path / "sprt")
    assert len(sprt) < 40 * len(MANY)


def test_resume_removes_stale_temporaries_and_reruns_a_truncated_trace(tmp_path: Path) -> None:
    from capreq.trials.trace import read_trial_metadata

    config = parse_config(raw_config(log_traces=True))
    teams = TEAMS.iloc[:1]
    first = run_sweep(config, teams, tmp_path)
    folder = tmp_path / "traces/look/1-0"
    stale = folder / ".0.mcap.0123456789ab.mcap.tmp"
    stale.write_bytes(b"half a log")
    trace = folder / "0.mcap"
    whole = trace.read_bytes()
    trace.write_bytes(whole[: len(whole) // 2])  # what a kill during a copy could leave
    again = run_sweep(config, teams, tmp_path)
    assert not stale.exists()
    assert read_trial_metadata(trace)["task"] == "look"
    pd.testing.assert_frame_equal(first, again)


WORKER_SCRIPT = """
import os, sys, pathlib
import pandas as pd
from capreq.config import parse_config
from capreq.sim import run_sweep
raw = {raw!r}
teams = pd.read_json({teams!r})
run_sweep(parse_config(raw), teams, pathlib.Path({out!r}), workers=2)
"""

SLOW_EVALUATOR = """
import os, pathlib, time
def slow(task, team, seed):
    pathlib.Path({pids!r}, str(os.getpid())).touch()
    time.sleep(0.2)
    return 1.0
"""


def test_pool_workers_exit_when_the_sweep_process_is_killed(tmp_path: Path) -> None:
    import os
    import signal
    import subprocess
    import time

    pids = tmp_path / "pids"
    pids.mkdir()
    (tmp_path / "slow_eval.py").write_text(SLOW_EVALUATOR.format(pids=str(pids)))
    raw = raw_config(evaluator="slow_eval:slow", trials=50)
    teams = tmp_path / "teams.json"
    MANY.to_json(teams)
    script = WORKER_SCRIPT.format(raw=raw, teams=str(teams), out=str(tmp_path / "out"))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), *sys.path])}
    proc = subprocess.Popen([sys.executable, "-c", script], env=env)
    try:
        deadline = time.monotonic() + 60
        while len(list(pids.iterdir())) < 2 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
        workers = [int(p.name) for p in pids.iterdir()]
        assert len(workers) >= 2, "the pool never started"
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    deadline = time.monotonic() + 20
    while any(process_running(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(process_running(pid) for pid in workers)
