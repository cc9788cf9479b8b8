"""The learn stage: config masks, fitting the labels, the report, and its named errors."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from capreq.config import ExperimentConfig, parse_config
from capreq.errors import ConfigError, DataError
from capreq.learn._stage import learn_from_labels
from capreq.learn._stage_inputs import masks_from_config
from capreq.space import team_id
from capreq.trials._labels import label_table
from capreq.trials._sampling import task_space

TYPES = ["scout", "hauler", "lifter"]


def make_config(**learning: object) -> ExperimentConfig:
    """Explore needs perception (all types), carry needs manipulation (hauler, lifter)."""
    return parse_config(
        {
            "experiment": "stage",
            "agent_types": [
                {"name": "scout", "speed_mps": 1.0, "perception_range_m": 1.5},
                {"name": "hauler", "speed_mps": 0.5, "perception_range_m": 1.0, "manipulation": "light"},
                {"name": "lifter", "speed_mps": 0.5, "perception_range_m": 1.0, "manipulation": "heavy"},
            ],
            "tasks": [
                {"name": "explore", "kind": "explore", "threshold_s": 100.0},
                {"name": "carry", "kind": "pick_light", "threshold_s": 60.0},
            ],
            "sampling": {"max_per_type": 3, "max_team_size": 4},
            "learning": {
                "capabilities": ["P", "M"],
                "capability_mask": {"P": TYPES, "M": ["hauler", "lifter"]},
                "requirement_mask": {"explore": ["P"], "carry": ["M"]},
                **learning,
            },
        }
    )


# Ground truth inside the masks: perception 2/1/1 (normalised), manipulation 0/1/3.
TRUE_A = np.array([[0.5, 0.25, 0.25], [0.0, 0.25, 0.75]])
TRUE_B = np.array([[0.75, 0.0], [0.0, 0.75]])


def true_labels(config: ExperimentConfig) -> pd.DataFrame:
    """Every team of every task, labelled by the ground truth."""
    frames = []
    for m, task in enumerate(config.tasks):
        teams = task_space(config, task).enumerate()
        valid = np.all(teams @ TRUE_A.T >= TRUE_B[:, m] - 1e-9, axis=1)
        frame = pd.DataFrame(teams, columns=TYPES)
        frame.insert(0, "team_id", [team_id(t) for t in teams])
        frame.insert(0, "task", task.name)
        frame["valid"] = valid
        frames.append(frame)
    return pd.concat(frames, ignore_index=True)


def test_masks_from_config() -> None:
    capability_mask, requirement_mask = masks_from_config(make_config())
    np.testing.assert_array_equal(capability_mask, [[True, True, True], [False, True, True]])
    np.testing.assert_array_equal(requirement_mask, [[True, False], [False, True]])
    # Unlisted capability: any type may hold it; unlisted task: may need every capability.
    open_prior = make_config(capability_mask={"M": ["lifter"]}, requirement_mask={"carry": []})
    capability_mask, requirement_mask = masks_from_config(open_prior)
    np.testing.assert_array_equal(capability_mask, [[True, True, True], [False, False, True]])
    np.testing.assert_array_equal(requirement_mask, [[True, False], [True, False]])
    with pytest.raises(ConfigError, match=r"capability_mask\[M\]: empty"):  # refused when the config is read
        masks_from_config(make_config(capability_mask={"P": TYPES, "M": []}))


def test_learns_the_masks_and_reports() -> None:
    config = make_config()
    labels = true_labels(config)
    model, report = learn_from_labels(labels, config)
    assert model.agent_types == tuple(TYPES) and model.tasks == ("explore", "carry")
    np.testing.assert_allclose(model.A.sum(axis=1), 1.0)
    assert model.A[1, 0] == 0.0 and model.b[0, 1] == 0.0 and model.b[1, 0] == 0.0
    # Known answer: on the whole configuration space the LP recovers the ground truth.
    np.testing.assert_allclose(model.A, TRUE_A, atol=1e-6)
    np.testing.assert_allclose(model.b, TRUE_B, atol=1e-6)
    predicted = model.predict(labels[TYPES].to_numpy(), labels["task"].tolist())
    valid = labels["valid"].to_numpy()
    assert not np.any(valid & ~predicted)  # the LP keeps every training positive valid
    assert [c["status"] for c in report["capabilities"]] == ["optimal", "optimal"]
    assert report["training_error"] == 0.0 and report["negatives_accepted"] == 0
    assert all(c["objective"] > 0 for c in report["capabilities"])
    per_task = {row["task"]: row for row in report["tasks"]}
    for task in ("explore", "carry"):
        mine = labels["task"].to_numpy() == task
        errors = int(np.sum(predicted[mine] != valid[mine]))
        assert per_task[task]["n_errors"] == errors
        assert per_task[task]["error"] == pytest.approx(errors / mine.sum())
        assert per_task[task]["false_rejects"] == 0
    assert report["negatives_accepted"] == int(np.sum(predicted & ~valid))
    assert report["n_labels"] == len(labels) and report["n_valid"] == int(valid.sum())
    assert report["backend"] == "highs" and report["alpha_b"] == 1.0 and report["alpha_a"] == 0.25
    assert report["fit_seconds"] >= 0
    json.dumps(report, allow_nan=False)  # the report is strict JSON


def test_model_error_matches_label_table() -> None:
    config = make_config()
    labels = true_labels(config)
    model, report = learn_from_labels(labels, config)
    trials = labels.assign(
        trial=0, completion_s=np.where(labels["valid"], 10.0, np.nan), completed=labels["valid"]
    )
    table = label_table(trials, labels, config, model)
    assert list(table["error"]) == pytest.approx([row["error"] for row in report["tasks"]])


def test_named_errors() -> None:
    config = make_config()
    labels = true_labels(config)
    no_carry = labels.assign(valid=labels["valid"] & (labels["task"] == "explore"))
    with pytest.raises(DataError, match=r"task 'carry': none of its \d+ labelled teams is valid"):
        learn_from_labels(no_carry, config)
    with pytest.raises(DataError, match=r"missing column\(s\) \['valid'\]"):
        learn_from_labels(labels.drop(columns="valid"), config)
    with pytest.raises(DataError, match="unknown task"):
        learn_from_labels(labels.assign(task="swim"), config)
    with pytest.raises(DataError, match="no labelled teams"):
        learn_from_labels(labels.iloc[:0], config)
