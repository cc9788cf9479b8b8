"""The typed `allocation:` and `learning.negative_options` sections: checked at load, dumped as written."""

from __future__ import annotations

import inspect
import json
from pathlib import Path
from typing import get_args

import pytest
import yaml

from capreq.allocate import ScenarioConfig, build_problem, scenario_config
from capreq.config import (
    AllocationConfig,
    ExperimentConfig,
    NegativeOptions,
    apply_overrides,
    example_config,
    load_config,
    parse_config,
)
from capreq.errors import ConfigError
from capreq.learn.negatives import PLACEMENTS, POLISHES, fit_with_negatives
from capreq.model import CapabilityModel
from tests.helpers import REPO, raw_config

CONFIGS = sorted((REPO / "configs").glob("*.yaml"))
PLACES = {"explore": [1, 1], "pick_light": [2.0, 2]}


def canonical(value: object) -> str:
    """The JSON text a cache key hashes (30 and 30.0 differ here, unlike under ==)."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_every_shipped_config_loads_and_dumps_its_sections_as_written(path: Path) -> None:
    """The allocation and negative-options dumps (cache-key parts) are the YAML's, ints and all."""
    raw = yaml.safe_load(path.read_text())
    config = load_config(path)
    assert isinstance(config.allocation, AllocationConfig)
    dump = config.section_dump("allocation", "learning")
    assert canonical(dump["allocation"]) == canonical(raw["allocation"])
    assert canonical(dump["learning"]["negative_options"]) == canonical(
        raw["learning"].get("negative_options", {})
    )
    again = ExperimentConfig.model_validate(json.loads(config.model_dump_json()))  # deployments, workers
    assert canonical(again.model_dump(mode="json")) == canonical(config.model_dump(mode="json"))
    tuned = apply_overrides(config, {"sim.trials": 3})  # --set of another section
    assert canonical(tuned.section_dump("allocation")) == canonical({"allocation": raw["allocation"]})


def test_the_section_is_typed_and_dumps_only_what_was_written() -> None:
    config = parse_config(raw_config(allocation={"task_locations": PLACES, "area_m": 30, "fleet": 2}))
    scen = config.allocation
    assert scen is not None and scen is scenario_config(config)
    assert scen.area_m == 30.0 and scen.task_locations["explore"] == (1.0, 1.0) and scen.solver == "highs"
    assert canonical(config.section_dump("allocation")["allocation"]) == (
        '{"area_m":30,"fleet":2,"task_locations":{"explore":[1,1],"pick_light":[2.0,2]}}'
    )
    changed = scen.model_copy(update={"time_weight": 2, "fleet": 3})  # changed fields dump their values
    assert changed.model_dump(mode="json") == {
        "task_locations": PLACES,
        "area_m": 30,
        "fleet": 3,
        "time_weight": 2.0,
    }
    tuned = apply_overrides(config, {"allocation.time_weight": 2})
    assert tuned.allocation is not None and tuned.allocation.time_weight == 2.0
    assert tuned.section_dump("allocation")["allocation"] == {**scen.model_dump(), "time_weight": 2}
    assert ScenarioConfig is AllocationConfig
    assert example_config(allocation={"task_locations": {"look": [1, 1], "fetch": [2, 2]}}).allocation


def test_no_section_is_none_and_the_accessor_says_so() -> None:
    config = example_config()
    assert config.allocation is None and config.section_dump("allocation") == {"allocation": None}
    with pytest.raises(ConfigError, match="the config has no `allocation` section"):
        scenario_config(config)


@pytest.mark.parametrize(
    ("allocation", "message"),
    [
        (
            {"task_locations": {**PLACES, "lift": [1, 1]}},
            "allocation.task_locations: unknown task(s) ['lift']; known: ['explore', 'pick_light']",
        ),
        (
            {"task_locations": PLACES, "fleet": {"flyer": 1}},
            "allocation.fleet: unknown agent type(s) ['flyer']; known: ['lifter', 'scout']",
        ),
        (
            {"task_locations": PLACES, "energy_limit": {"flyer": 1.0}},
            "allocation.energy_limit: unknown agent type(s) ['flyer']; known: ['lifter', 'scout']",
        ),
        (
            {"task_locations": {"explore": [1, 1]}},
            "allocation.task_locations: no place for task(s) ['pick_light']",
        ),
        (
            {"task_locations": PLACES, "fleet": {"scout": 1}},
            "allocation.fleet: no value for agent type(s) ['lifter']",
        ),
        (
            {"task_locations": PLACES, "energy_limit": {"lifter": 9.0}},
            "allocation.energy_limit: no value for agent type(s) ['scout']",
        ),
        ({"task_locations": PLACES, "area_m": 0}, "allocation.area_m: Input should be greater than 0"),
        ({"task_locations": PLACES, "colour": "red"}, "allocation.colour: Extra inputs are not permitted"),
        ({"area_m": 5}, "allocation.task_locations: Field required"),
        (
            {"task_locations": {"explore": [1, 1], "pick_light": [40, 2]}},
            "allocation.task_locations: pick_light at (40.0, 2.0) lies outside the 30 m area",
        ),
        (
            {"task_locations": PLACES, "depot": [0, 31]},
            "allocation.depot: (0.0, 31.0) lies outside the 30 m area",
        ),
        ({"task_locations": PLACES, "fleet": -1}, "allocation.fleet: counts must be >= 0"),
        ({"task_locations": PLACES, "energy_limit": -1}, "allocation.energy_limit: must be >= 0"),
        (
            {"task_locations": PLACES, "teams": "robust", "formulation": "paper"},
            "allocation.teams: robust needs formulation strong or arc (paper ignores team lists)",
        ),
    ],
)
def test_a_bad_section_is_refused_at_load_naming_the_field(allocation: dict, message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        parse_config(raw_config(allocation=allocation), source="x.yaml")
    assert str(caught.value) == f"x.yaml: {message}"


def test_the_problem_reads_the_validated_section() -> None:
    allocation = {"task_locations": PLACES, "fleet": {"scout": 1, "lifter": 3}}
    config = parse_config(raw_config(allocation=allocation))
    names = (("scout", "lifter"), ("P",), ("explore", "pick_light"))
    model = CapabilityModel(*names, [[1.0, 1.0]], [[1.0, 1.0]])
    problem, scenario = build_problem(config, model)
    assert problem.fleet.tolist() == [1, 3] and scenario.locations[1].tolist() == [2.0, 2.0]


def test_negative_options_repeat_the_learners_defaults_and_choices() -> None:
    """The defaults shown are fit_with_negatives' own; only the options given reach it."""
    defaults = {
        name: p.default
        for name, p in inspect.signature(fit_with_negatives).parameters.items()
        # the learner sets these itself (its alpha weights, a level fit's shape), no config option does
        if p.kind is p.KEYWORD_ONLY
        and name not in ("alpha_a", "alpha_b", "floor", "column_cost", "dominance_key")
    }
    fields = NegativeOptions.model_fields
    assert {name: f.default for name, f in fields.items()} == defaults
    assert set(get_args(fields["placement"].annotation)) == set(PLACEMENTS)
    assert set(get_args(fields["polish"].annotation)) == set(POLISHES)
    learning = {**raw_config()["learning"], "use_negatives": True, "negative_options": {"milp_time_limit": 5}}
    config = parse_config(raw_config(learning=learning))
    assert config.learning.negative_options.options() == {"milp_time_limit": 5.0}
    assert config.section_dump("learning")["learning"]["negative_options"] == {"milp_time_limit": 5}
    with pytest.raises(ConfigError, match=r"learning\.negative_options\.polsh: Extra inputs"):
        parse_config(raw_config(learning={**learning, "negative_options": {"polsh": "none"}}))
    with pytest.raises(ConfigError, match=r"learning\.negative_options\.polish: Input should be 'milp'"):
        parse_config(raw_config(learning={**learning, "negative_options": {"polish": "yes"}}))
