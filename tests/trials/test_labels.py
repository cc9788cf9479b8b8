"""Validity labels from trials: k-of-n, Wilson and Clopper-Pearson rules, Table III, named errors."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest

from capreq.config import ExperimentConfig, parse_config
from capreq.errors import ConfigError, DataError
from capreq.model import CapabilityModel
from capreq.trials._labels import label_table, label_trials, required_successes, success_lower_bound

TYPES = ["scout", "lifter"]


def tiny_config(
    rule: str = "k_of_n", confidence: float = 0.9, min_probability: float = 0.8
) -> ExperimentConfig:
    """Two agent types, two tasks: explore (either type) and pick (needs a lifter)."""
    return parse_config(
        {
            "experiment": "tiny",
            "agent_types": [
                {"name": "scout", "speed_mps": 1.0, "perception_range_m": 1.5},
                {
                    "name": "lifter",
                    "speed_mps": 0.5,
                    "perception_range_m": 1.0,
                    "manipulation": "light",
                    "pick_time_s": {"light": 5.0},
                },
            ],
            "tasks": [
                {"name": "explore", "kind": "explore", "threshold_s": 100.0},
                {"name": "pick", "kind": "pick_light", "threshold_s": 50.0, "required_any": [["lifter"]]},
            ],
            "labeling": {"rule": rule, "confidence": confidence, "min_probability": min_probability},
            "learning": {
                "capabilities": ["P", "M"],
                "capability_mask": {"P": ["scout", "lifter"], "M": ["lifter"]},
                "requirement_mask": {"explore": ["P"], "pick": ["M"]},
            },
        }
    )


def trials_for(
    task: str, counts: tuple[int, int], times: list[float | None], failures: list[str] | None = None
) -> pd.DataFrame:
    """Trial rows of one team; None means the trial did not complete."""
    n = len(times)
    return pd.DataFrame(
        {
            "task": task,
            "team_id": f"{counts[0]}-{counts[1]}",
            "scout": counts[0],
            "lifter": counts[1],
            "trial": range(n),
            "seed": range(n),
            "completion_s": [math.nan if t is None else t for t in times],
            "completed": [t is not None for t in times],
            "failure": failures or ["" if t is not None else "time cap" for t in times],
            "trace": "",
        }
    )


def example_trials() -> pd.DataFrame:
    """Four teams with known successes: 5/5, 4/5 (one too slow), 3/5 (two crashed), 0/5."""
    return pd.concat(
        [
            trials_for("explore", (2, 0), [50, 60, 70, 80, 90]),
            trials_for("explore", (1, 0), [50, 60, 70, 80, 130]),
            trials_for(
                "pick",
                (0, 1),
                [10, 20, 30, None, None],
                ["", "", "", "crash: ValueError('x')", "crash: ValueError('x')"],
            ),
            trials_for("pick", (1, 1), [60, 70, 80, 90, 100]),
        ],
        ignore_index=True,
    )


def test_k_of_n_is_the_papers_four_of_five() -> None:
    labels = label_trials(example_trials(), tiny_config())
    assert list(labels["team_id"]) == ["2-0", "1-0", "0-1", "1-1"]
    assert list(labels["n_success"]) == [5, 4, 3, 0]
    assert list(labels["valid"]) == [True, True, False, False]
    assert list(labels["required_successes"]) == [4, 4, 4, 4]
    assert list(labels["success_share"]) == [1.0, 0.8, 0.6, 0.0]
    crashed = labels.iloc[2]
    assert crashed["n_failed"] == 2 and crashed["n_completed"] == 3
    assert crashed["failures"] == "crash: ValueError('x')"
    assert list(labels["threshold_s"]) == [100.0, 100.0, 50.0, 50.0]
    assert list(labels[TYPES].itertuples(index=False, name=None)) == [(2, 0), (1, 0), (0, 1), (1, 1)]


def test_threshold_is_inclusive_and_ceil_is_float_safe() -> None:
    config = tiny_config(min_probability=0.7)
    # 7 of 10 at p = 0.7: 0.7 * 10 is 7.000000000000001 in floats, still valid.
    trials = trials_for("explore", (1, 0), [100.0] * 7 + [100.5] * 3)
    labels = label_trials(trials, config)
    assert labels.loc[0, "n_success"] == 7 and bool(labels.loc[0, "valid"])
    assert required_successes(10, "k_of_n", 0.7, 0.9) == 7


def test_clopper_pearson_known_values() -> None:
    # One-sided lower bound with k = n: alpha ** (1 / n); with k = 0 it is 0.
    bounds = success_lower_bound(np.array([5, 0, 19]), np.array([5, 5, 20]), "clopper_pearson", 0.9)
    assert bounds[0] == pytest.approx(0.1 ** (1 / 5))
    assert bounds[1] == 0.0
    from scipy.stats import binom

    # Definition: P(X >= 19 | n = 20, p = LB) = 1 - confidence.
    assert binom.sf(18, 20, bounds[2]) == pytest.approx(0.1, rel=1e-6)


def test_wilson_known_value() -> None:
    # Wilson score lower bound, z = 1.2816 (90 % one-sided), 18 of 20.
    z, p, n = 1.2815515655446004, 0.9, 20
    expected = (p + z * z / (2 * n) - z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))) / (1 + z * z / n)
    assert success_lower_bound(np.array([18]), np.array([20]), "wilson", 0.9)[0] == pytest.approx(expected)


def test_bound_rules_need_more_evidence_than_k_of_n() -> None:
    trials = pd.concat(
        [
            trials_for("explore", (1, 0), [10.0] * 20),
            trials_for("explore", (2, 0), [10.0] * 18 + [500.0] * 2),
        ],
        ignore_index=True,
    )
    for rule in ("wilson", "clopper_pearson"):
        labels = label_trials(trials, tiny_config(rule=rule, confidence=0.9))
        assert list(labels["valid"]) == [True, False], rule  # 20/20 passes, 18/20 does not
        assert labels["lower_bound"].between(0, 1).all()
    assert list(label_trials(trials, tiny_config())["valid"]) == [True, True]


def test_warns_when_n_is_too_small_for_the_bound() -> None:
    with pytest.warns(UserWarning, match="can never reach"):
        labels = label_trials(example_trials(), tiny_config(rule="clopper_pearson"))
    assert not labels["valid"].any()
    assert (labels["required_successes"] == 6).all()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        label_trials(example_trials(), tiny_config())  # k_of_n: no warning


def test_team_from_id_only_and_completed_from_time() -> None:
    trials = example_trials().drop(columns=["scout", "lifter", "completed", "failure"])
    labels = label_trials(trials, tiny_config())
    assert list(labels["n_success"]) == [5, 4, 3, 0]
    assert list(labels["scout"]) == [2, 1, 0, 1]


def test_named_errors() -> None:
    config = tiny_config()
    trials = example_trials()
    with pytest.raises(DataError, match="missing column"):
        label_trials(trials.drop(columns=["completion_s"]), config)
    bad = trials.copy()
    bad.loc[3, "task"] = "fly"
    with pytest.raises(DataError, match=r"row 3: unknown task.*fly"):
        label_trials(bad, config)
    bad = trials.copy()
    bad.loc[7, "completion_s"] = -1.0
    with pytest.raises(DataError, match="row 7, column completion_s: negative"):
        label_trials(bad, config)
    bad = trials.copy()
    bad.loc[2, "team_id"] = "9-9"
    with pytest.raises(DataError, match="row 2: team_id '9-9' disagrees"):
        label_trials(bad, config)
    with pytest.raises(DataError, match="appears twice"):
        label_trials(pd.concat([trials, trials.iloc[[0]]], ignore_index=True), config)
    broken = config.model_copy(deep=True)
    broken.tasks[1].threshold_s = None
    with pytest.raises(ConfigError, match=r"tasks\[1\] \(pick\).threshold_s: missing"):
        label_trials(trials, broken)
    broken.tasks[1].threshold_s = 0.0
    with pytest.raises(ConfigError, match="must be > 0"):
        label_trials(trials, broken)


def test_label_table_matches_table_three() -> None:
    config = tiny_config()
    trials = example_trials()
    labels = label_trials(trials, config)
    # A model that accepts teams with a lifter for pick and any team for explore.
    model = CapabilityModel(
        ("scout", "lifter"),
        ("P", "M"),
        ("explore", "pick"),
        np.array([[1.0, 1.0], [0.0, 1.0]]),
        np.array([[1.0, 0.0], [0.0, 1.0]]),
    )
    table = label_table(trials, labels, config, model)
    explore, pick = table.iloc[0], table.iloc[1]
    assert (explore["n_teams"], explore["n_trials"], explore["n_valid"]) == (2, 10, 2)
    assert (explore["min_s"], explore["max_s"], explore["threshold_s"]) == (50.0, 130.0, 100.0)
    assert explore["mean_s"] == pytest.approx((350 + 390) / 10)
    assert explore["error"] == 0.0
    assert (pick["n_teams"], pick["n_completed"], pick["n_failed"], pick["n_valid"]) == (2, 8, 2, 0)
    assert (pick["min_s"], pick["max_s"]) == (10.0, 100.0)
    assert pick["n_errors"] == 2 and pick["error"] == 1.0  # both pick teams predicted valid
    assert "error" not in label_table(trials, labels, config).columns


def test_label_table_rejects_a_model_of_other_types() -> None:
    config = tiny_config()
    labels = label_trials(example_trials(), config)
    other = CapabilityModel(("a", "b"), ("P", "M"), ("explore", "pick"), np.eye(2), np.eye(2))
    with pytest.raises(DataError, match="model does not match"):
        label_table(example_trials(), labels, config, other)
