"""The capability model, configuration spaces and the sample stage."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from capreq.config import parse_config
from capreq.errors import ConfigError, DataError
from capreq.model import CapabilityModel
from capreq.space import TeamSpace, parse_team, team_id
from capreq.trials._sampling import sample_teams, space_sizes

TYPES = ["smallbot1", "smallbot2", "largebot1", "largebot2", "largebot3"]


def small_model() -> CapabilityModel:
    """Two capabilities, three types, two tasks."""
    return CapabilityModel(
        ("a", "b", "c"),
        ("P", "M"),
        ("t1", "t2"),
        np.array([[1.0, 2.0, 0.0], [0.0, 1.0, 1.0]]),
        np.array([[2.0, 0.0], [0.0, 2.0]]),
    )


def test_predict_uses_every_row_with_tolerance() -> None:
    model = small_model()
    teams = np.array([[2, 0, 0], [0, 0, 1], [0, 1, 1], [0, 0, 2]])
    assert model.predict(teams, ["t1", "t1", "t2", "t2"]).tolist() == [True, False, True, True]
    # exactly on the boundary minus a rounding error still counts as valid
    nearly = CapabilityModel(model.agent_types, model.capabilities, model.tasks, model.A, model.b + 1e-9)
    assert nearly.predict(np.array([[2, 0, 0]]), [0]).tolist() == [True]


def test_tables_and_json_round_trip() -> None:
    model = small_model()
    back = CapabilityModel.from_tables(model.capability_table(), model.requirement_table())
    np.testing.assert_array_equal(back.A, model.A)
    np.testing.assert_array_equal(back.b, model.b)
    assert back.tasks == model.tasks
    again = CapabilityModel.from_json(model.to_json())
    np.testing.assert_array_equal(again.b, model.b)


def test_model_errors_name_the_fault() -> None:
    with pytest.raises(DataError, match="capability_matrix has shape"):
        CapabilityModel(("a",), ("P",), ("t",), np.ones((2, 1)), np.ones((1, 1)))
    with pytest.raises(DataError, match="unknown task 'zz'"):
        small_model().predict(np.ones((1, 3)), ["zz"])
    with pytest.raises(DataError, match="missing column"):
        CapabilityModel.from_tables(pd.DataFrame({"capability": []}), pd.DataFrame())


@pytest.mark.parametrize(
    ("kwargs", "expected"),
    [
        ({}, 125),
        ({"allowed_types": ["largebot2", "largebot3"]}, 14),
        ({"allowed_types": ["largebot2", "largebot3"], "required_any": [["largebot3"]]}, 10),
        ({"allowed_types": ["largebot3"]}, 4),
        ({"required_any": [["largebot2", "largebot3"]]}, 91),
    ],
)
def test_paper_case_study_space_sizes(kwargs: dict, expected: int) -> None:
    space = TeamSpace.from_names(TYPES, 4, max_team_size=4, **kwargs)
    teams = space.enumerate()
    assert len(teams) == expected == space.count()
    assert len({tuple(t) for t in teams}) == expected  # no duplicates
    assert space.contains(teams).all()
    assert (teams.sum(axis=1) > 0).all()


def test_uncapped_space_is_the_full_grid_without_the_empty_team() -> None:
    assert TeamSpace((5,) * 4).count() == 6**4 - 1


def test_sample_is_seeded_and_without_replacement() -> None:
    space = TeamSpace.from_names(TYPES, 4, max_team_size=4)
    first = space.sample(20, np.random.default_rng(3))
    again = space.sample(20, np.random.default_rng(3))
    np.testing.assert_array_equal(first, again)
    assert len({tuple(t) for t in first}) == 20
    assert len(space.sample(500, np.random.default_rng(0))) == 125


def test_space_errors_name_the_fault() -> None:
    with pytest.raises(ConfigError, match="unknown agent type 'robot9'"):
        TeamSpace.from_names(TYPES, 4, allowed_types=["robot9"])
    with pytest.raises(ConfigError, match="none of its types is allowed"):
        TeamSpace.from_names(TYPES, 4, allowed_types=["smallbot1"], required_any=[["largebot3"]])


def minimal_config() -> dict:
    """A tiny valid experiment config."""
    return {
        "experiment": "tiny",
        "seed": 1,
        "agent_types": [{"name": n, "speed_mps": 0.5, "perception_range_m": 1.0} for n in TYPES],
        "tasks": [
            {"name": "explore", "kind": "explore", "threshold_s": 100, "n_samples": 7},
            {"name": "heavy", "kind": "pick_heavy", "threshold_s": 100, "allowed_types": ["largebot3"]},
        ],
        "learning": {
            "capabilities": ["P"],
            "capability_mask": {"P": TYPES},
            "requirement_mask": {"explore": ["P"]},
        },
    }


def test_sample_stage_table() -> None:
    config = parse_config(minimal_config())
    teams = sample_teams(config, np.random.default_rng(0))
    assert list(teams.columns) == ["task", "team_id", *TYPES]
    assert teams.groupby("task").size().to_dict() == {"explore": 7, "heavy": 4}
    assert space_sizes(config) == {"explore": 125, "heavy": 4}
    row = teams.iloc[0]
    assert row.team_id == team_id(row[TYPES].tolist())
    assert parse_team(row.team_id, 5) == tuple(row[TYPES])


def test_config_errors_name_the_field() -> None:
    raw = minimal_config()
    raw["tasks"][0]["threshold_s"] = -3
    with pytest.raises(ConfigError, match=r"tiny.yaml: tasks.0.threshold_s"):
        parse_config(raw, source="tiny.yaml")
    raw = minimal_config()
    raw["tasks"][1]["allowed_types"] = ["hovercraft"]
    with pytest.raises(ConfigError, match="unknown agent type 'hovercraft'"):
        parse_config(raw)
