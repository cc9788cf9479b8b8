"""Threshold calibration on a known-answer evaluator, and the story checks."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from capreq.config import ExperimentConfig, TaskConfig, parse_config
from capreq.experiment._calibrate import calibrate, space_teams
from capreq.experiment._story import story_checks
from capreq.model import CapabilityModel


def linear_eval(task: TaskConfig, team: dict[str, int], seed: int) -> float:
    """Completion time 120 / (a + 2 b) plus seeded jitter: validity is linear in the counts."""
    rng = np.random.default_rng(seed)
    return 120.0 / (team["a"] + 2 * team["b"]) * (1 + 0.02 * rng.standard_normal())


def config(**task_extra: object) -> ExperimentConfig:
    """Two types, one explore task, a linear evaluator."""
    return parse_config(
        {
            "experiment": "cal",
            "seed": 1,
            "agent_types": [
                {"name": "a", "speed_mps": 0.3, "perception_range_m": 1.0},
                {"name": "b", "speed_mps": 0.3, "perception_range_m": 1.5},
            ],
            "tasks": [{"name": "look", "kind": "explore", "threshold_s": 10, **task_extra}],
            "sampling": {"max_per_type": 3, "max_team_size": 4},
            "sim": {"trials": 5, "workers": 1, "evaluator": f"{__name__}:linear_eval"},
            "learning": {
                "capabilities": ["P"],
                "capability_mask": {"P": ["a", "b"]},
                "requirement_mask": {"look": ["P"]},
            },
        }
    )


def test_calibration_finds_a_separating_threshold(tmp_path: Path) -> None:
    cfg = config(n_samples=6)
    assert len(space_teams(cfg)) == 12
    result = calibrate(cfg, tmp_path, n_draws=3)
    row = result.table.iloc[0]
    assert row["error_space"] == 0 and row["error_samples"] == 0
    assert 0.2 <= row["valid_share"] <= 0.9
    threshold = result.thresholds["look"]
    assert row["threshold_s"] == threshold and threshold % 0.5 == 0
    # The threshold splits the "a + 2b" lattice between two of its levels.
    levels = sorted({120.0 / (a + 2 * b) for a in range(4) for b in range(4) if 0 < a + b <= 4})
    assert not any(abs(threshold - level) < 0.03 * level for level in levels)
    assert len(result.trials) == 12 * 10  # two independent halves of five trials
    assert row["halves_disagree"] == 0


def test_story_checks_follow_the_physics() -> None:
    cfg = config()
    good = CapabilityModel(("a", "b"), ("P",), ("look",), np.array([[0.3, 0.7]]), np.array([[1.0]]))
    bad = CapabilityModel(("a", "b"), ("P",), ("look",), np.array([[0.5, 0.5]]), np.array([[1.0]]))
    assert story_checks(good, cfg) == {"perception": True}
    assert story_checks(bad, cfg) == {"perception": False}
