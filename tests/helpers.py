"""Builders the test packages share: small experiment configs, free ports, stopping servers, and
`capreq` processes started as a terminal starts them."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

from capreq.config import ExperimentConfig, parse_config

REPO = Path(__file__).resolve().parents[1]
CASE_STUDY = REPO / "configs" / "paper_case_study.yaml"


def raw_config(**extra: object) -> dict:
    """A small valid experiment config mapping."""
    raw = {
        "experiment": "tiny",
        "seed": 3,
        "agent_types": [
            {"name": "scout", "speed_mps": 0.5, "perception_range_m": 1.5},
            {
                "name": "lifter",
                "speed_mps": 0.4,
                "perception_range_m": 1.0,
                "manipulation": "heavy",
                "pick_time_s": {"light": 5.0, "heavy": 8.0},
            },
        ],
        "tasks": [
            {"name": "explore", "kind": "explore", "threshold_s": 120, "n_samples": 3},
            {"name": "pick_light", "kind": "pick_light", "threshold_s": 120, "allowed_types": ["lifter"]},
        ],
        "sampling": {"max_per_type": 2, "max_team_size": 2},
        "sim": {"trials": 2, "region_m": 3.0, "log_traces": False, "workers": 1},
        "learning": {
            "capabilities": ["P", "M"],
            "capability_mask": {"P": ["scout", "lifter"], "M": ["lifter"]},
            "requirement_mask": {"explore": ["P"], "pick_light": ["M"]},
        },
    }
    raw.update(extra)
    return raw


def tiny_config(data_dir: Path, **extra: object) -> ExperimentConfig:
    """Two tasks, a handful of teams, two trials each, no trace logs: seconds per full pipeline."""
    return parse_config(raw_config(data_dir=str(data_dir), **extra))


def free_port() -> int:
    """A free loopback port."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def stop(proc: subprocess.Popen) -> None:
    """Stop a process (and its children) by its PID's process group."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def user_env(**extra: str) -> dict[str, str]:
    """A user's shell for a `capreq` process: no PREFECT_API_URL, and PREFECT_HOME left to default to
    the working directory's .prefect (so a run starts that project's server: stop it with the
    `project_home` fixture); wide output, and a long server start-up allowed on a loaded machine."""
    env = {k: v for k, v in os.environ.items() if k not in ("PREFECT_API_URL", "PREFECT_HOME")}
    return {**env, "COLUMNS": "160", "PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS": "600", **extra}


@contextlib.contextmanager
def own_session(command: list[str], cwd: Path, env: dict[str, str]) -> Iterator[subprocess.Popen[str]]:
    """`command` started as a terminal's job: in a session of its own, so `os.killpg(run.pid, sig)`
    reaches it and its workers as Ctrl-C does, its output captured; killed with its group if it still
    runs when the block ends."""
    run = subprocess.Popen(
        command,
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        yield run
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
            run.wait()


def wait_for_trials(run: subprocess.Popen[str], rows: Path, n: int, timeout_s: float) -> None:
    """Wait until `n` finished trials are under `rows` (trials.d) while `run` goes on; fail otherwise."""
    deadline = time.monotonic() + timeout_s
    while len(list(rows.rglob("*.json"))) < n:
        assert run.poll() is None, run.communicate()
        assert time.monotonic() < deadline, f"fewer than {n} trials finished in {timeout_s:.0f} s"
        time.sleep(0.1)
