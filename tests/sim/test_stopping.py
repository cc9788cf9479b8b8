"""The sweep stays within the machine: workers capped at its cores (noted once), Ctrl-C inside a trial."""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from capreq.config import MAX_TRIAL_STEPS, parse_config
from capreq.experiment import sample_and_simulate
from capreq.sim import _rounds
from tests.helpers import raw_config

BIN = Path(sys.executable).parent


def test_workers_beyond_the_cores_are_capped_with_one_line(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    monkeypatch.setattr(_rounds, "available_cores", lambda: 2)
    with caplog.at_level(logging.WARNING, logger="capreq.sim"):
        assert _rounds.capped_workers(24) == 2
        assert _rounds.capped_workers(2) == 2 and _rounds.capped_workers(1) == 1
    assert [r.getMessage() for r in caplog.records] == [
        "sim.workers: 24 processes asked for, 2 cores here: running 2"
    ]


def test_the_sweep_starts_no_more_processes_than_cores(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:

    started: list[int] = []

    class Pool:  # records the size the sweep asks for, runs nothing
        def __init__(self, max_workers: int, **kwargs: object) -> None:
            started.append(max_workers)
            raise RuntimeError("stop here")

    monkeypatch.setattr(_rounds, "available_cores", lambda: 2)
    monkeypatch.setattr(_rounds, "ProcessPoolExecutor", Pool)
    config = parse_config(raw_config(data_dir=str(tmp_path)))
    config = config.model_copy(update={"sim": config.sim.model_copy(update={"workers": 24})})
    with pytest.raises(RuntimeError, match="stop here"):
        sample_and_simulate(config)
    assert started == [2]


def test_ctrl_c_stops_simulate_inside_a_long_trial(tmp_path: Path) -> None:
    raw = raw_config(data_dir=str(tmp_path / "data"))
    # the finest clock the config allows: one trial is a million steps (minutes), so it stops mid-trial
    raw["sim"].update(workers=1, time_cap_s=600.0, dt_s=600.0 / MAX_TRIAL_STEPS, region_m=50.0)
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(raw))
    run = subprocess.Popen(
        [str(BIN / "capreq"), "simulate", str(config), "--no-logs"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 60
        while not (tmp_path / "data" / "tiny" / "teams.parquet").exists():  # written just before the sweep
            assert run.poll() is None, run.communicate()
            assert time.monotonic() < deadline, "the sweep did not start"
            time.sleep(0.1)
        time.sleep(1.0)  # inside the first trial
        os.killpg(run.pid, signal.SIGINT)
        out, err = run.communicate(timeout=30)
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
            run.wait()
    assert run.returncode == 130, out + err
    assert "Traceback" not in out + err and "interrupted: 0 finished trials are kept" in err
