"""Known answers the mutation run found missing in run planning: forcing, skipping and their reasons."""

from __future__ import annotations

import pandas as pd
import pytest

from capreq.config import parse_config
from capreq.errors import ConfigError
from capreq.pipeline import STAGES, plan_run, team_batches
from tests.helpers import raw_config

PLACES = {"task_locations": {"explore": [1.0, 1.0], "pick_light": [2.0, 2.0]}}


def plans(**options: str) -> dict[str, tuple[str, str]]:
    """stage -> (action, reason) for the tiny config with an allocation section."""
    config = parse_config(raw_config(allocation=PLACES))
    return {plan.stage: (plan.action, plan.reason) for plan in plan_run(config, **options)}


def test_from_and_only_together_are_refused_with_their_message() -> None:
    config = parse_config(raw_config(allocation=PLACES))
    with pytest.raises(ConfigError) as error:
        plan_run(config, from_stage="learn", only="learn")
    assert str(error.value) == "--from and --only exclude each other: pick one"


def test_from_allocate_with_an_allocation_section_forces_it_and_what_follows() -> None:
    got = plans(from_stage="allocate")
    before = STAGES[: STAGES.index("allocate")]
    assert all(got[stage] == ("cache", "") for stage in before)
    assert all(got[stage] == ("force", "--from allocate") for stage in STAGES[len(before) :])


def test_only_one_stage_forces_it_and_skips_the_later_ones() -> None:
    got = plans(only="label")
    at = STAGES.index("label")
    assert all(got[stage] == ("cache", "") for stage in STAGES[:at])
    assert got["label"] == ("force", "--only label")
    assert all(got[stage] == ("skip", "--only label") for stage in STAGES[at + 1 :])


def test_an_unknown_stage_name_is_refused_for_either_option() -> None:
    config = parse_config(raw_config(allocation=PLACES))
    for options in ({"from_stage": "lern"}, {"only": "lern"}):
        with pytest.raises(ConfigError, match="unknown stage 'lern'"):
            plan_run(config, **options)


def test_team_batches_interleave_every_row_once_and_keep_the_columns() -> None:
    teams = pd.DataFrame(
        {"task": list("aabbbcc"), "team_id": [f"{i}-0" for i in range(7)]}, index=range(10, 17)
    )
    assert [len(b) for b in team_batches(teams, 3)] == [3, 2, 2]
    first = team_batches(teams, 3)[0]
    assert first["team_id"].tolist() == ["0-0", "3-0", "6-0"] and list(first.columns) == ["task", "team_id"]
    assert first.index.tolist() == [0, 1, 2]
    for n in (0, 1):  # at least one batch, holding everything in order
        (only,) = team_batches(teams, n)
        assert only.equals(teams.reset_index(drop=True))
    assert [len(b) for b in team_batches(teams, 50)] == [1] * 7
    assert team_batches(teams.iloc[:0], 4) == []
