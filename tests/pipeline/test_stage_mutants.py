"""Known answers the mutation run found missing in the stage catalogue: skip reasons and named errors."""

from __future__ import annotations

import pytest

from capreq.artifacts import artifact_path
from capreq.config import parse_config
from capreq.errors import ConfigError
from capreq.pipeline import STAGE_SPECS, STAGES, main_artifact, plan_run, stage_spec
from capreq.pipeline._stages import producer, skip_reason
from tests.helpers import raw_config

PLACES = {"task_locations": {"explore": [1.0, 1.0], "pick_light": [2.0, 2.0]}}


def rig(**changes: object) -> dict:
    """raw_config with an allocation section, then each change applied to its first agent type or task."""
    raw = raw_config(allocation=PLACES)
    for where, field in changes.items():
        section = raw["agent_types"] if where == "agent" else raw["tasks"]
        del section[0][str(field)]
    return raw


def test_an_unknown_stage_lists_the_stages() -> None:
    with pytest.raises(ConfigError) as error:
        stage_spec("lern")
    assert str(error.value) == f"unknown stage 'lern'; stages: {', '.join(STAGES)}"


def test_no_stage_writes_an_unknown_artifact() -> None:
    with pytest.raises(KeyError, match=r"no stage writes 'nothing\.parquet'"):
        producer("nothing.parquet")


def test_each_skip_reason_is_said_and_only_for_its_stages() -> None:
    no_allocation = parse_config(raw_config())
    reasons = {spec.name: skip_reason(no_allocation, spec) for spec in STAGE_SPECS}
    assert reasons["allocate"] == reasons["execute"] == "no allocation section"
    assert {name for name, reason in reasons.items() if reason} == {"allocate", "execute"}
    full = parse_config(rig())
    assert all(skip_reason(full, spec) == "" for spec in STAGE_SPECS)


@pytest.mark.parametrize(
    "missing", [{"agent": "speed_mps"}, {"agent": "perception_range_m"}, {"task": "kind"}]
)
def test_a_rigs_config_skips_only_the_execution(missing: dict) -> None:
    config = parse_config(rig(**missing))
    reasons = {spec.name: skip_reason(config, spec) for spec in STAGE_SPECS}
    assert reasons["execute"] == "no simulator fields (a rig's config)"
    assert {name for name, reason in reasons.items() if reason} == {"execute"}
    plans = {plan.stage: (plan.action, plan.reason) for plan in plan_run(config)}
    assert plans["execute"] == ("skip", "no simulator fields (a rig's config)")


def test_each_stages_main_artifact_is_its_first_output() -> None:
    shown = {spec.name: main_artifact("data/demo", spec.name) for spec in STAGE_SPECS}
    assert shown == {
        "sample": "data/demo/teams.parquet",
        "simulate": "data/demo/trials.parquet",
        "label": "data/demo/labels.parquet",
        "learn": "data/demo/capabilities.parquet",
        "allocate": "data/demo/plan.parquet",
        "execute": "data/demo/execution.parquet",
        "visualize": "data/demo/recordings",
    }
    assert all(
        shown[stage] == str(artifact_path("data/demo", stage_spec(stage).writes[0])) for stage in STAGES
    )
