"""Builders the test packages share: small experiment configs, free ports, stopping servers."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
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
