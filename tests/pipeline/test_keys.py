"""Cache keys, table-driven over STAGE_SPECS: every config section a stage declares is in its key,
and a pipeline run with a changed section reruns the first stage that reads it and keeps earlier ones."""

from __future__ import annotations

import copy
from collections.abc import Callable
from pathlib import Path

import pytest

from capreq import pipeline
from capreq.config import ExperimentConfig, apply_overrides, parse_config
from capreq.pipeline import STAGE_SPECS, STAGES, stage_key_parts
from tests.helpers import raw_config, tiny_config

ALLOCATION = {
    "depot": [0.0, 0.0],
    "area_m": 4.0,
    "task_locations": {"explore": [1.0, 1.0], "pick_light": [2.0, 2.0]},
    "time_limit_s": 10.0,
    "fleet": 2,
}


def base_raw(sequential: str = "none") -> dict:
    """The tiny experiment with an allocation section, so that every stage has a key.

    With `sequential: none` every trial runs whatever the label, so the simulate stage reads neither
    thresholds nor the labeling rule; the sequential modes are checked apart.
    """
    return raw_config(allocation=dict(ALLOCATION), labeling={"sequential": sequential})


def set_path(*path: object, value: object) -> Callable[[dict], None]:
    """A change of the raw config: the value at `path` (keys and list indices)."""

    def change(raw: dict) -> None:
        node = raw
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value

    return change


# One change per section that every stage declaring the section reads; the sample stage ignores
# task kinds and thresholds, the simulate stage reads a task's name and kind only.
CHANGES: dict[str, Callable[[dict], None]] = {
    "experiment": set_path("experiment", value="tiny2"),
    "seed": set_path("seed", value=4),
    "agent_types": set_path("agent_types", 0, "speed_mps", value=0.6),
    "sampling": set_path("sampling", "max_per_type", value=1),
    "sim": set_path("sim", "dt_s", value=0.25),
    "labeling": set_path("labeling", "min_probability", value=0.6),
    "learning": set_path("learning", "alpha_a", value=0.5),
    "allocation": set_path("allocation", "time_weight", value=2.0),
    "execution": set_path("execution", value={"seeds": 3}),
}
TASK_CHANGES: dict[str, Callable[[dict], None]] = {
    "sample": set_path("tasks", 0, "n_samples", value=2),
    "simulate": set_path("tasks", 1, "kind", value="pick_heavy"),
}
DEFAULT_TASK_CHANGE = set_path("tasks", 0, "threshold_s", value=99)


def changed(change: Callable[[dict], None], sequential: str = "none") -> ExperimentConfig:
    """The base config with one change."""
    raw = base_raw(sequential)
    change(raw)
    return parse_config(raw)


def change_of(stage: str, section: str) -> Callable[[dict], None]:
    """The change of `section` that `stage` must see."""
    if section == "tasks":
        return TASK_CHANGES.get(stage, DEFAULT_TASK_CHANGE)
    return CHANGES[section]


def test_every_declared_section_has_a_change() -> None:
    """The table covers every section any stage declares (a new section needs a row here)."""
    declared = {section for spec in STAGE_SPECS for section in spec.sections}
    assert declared == {*CHANGES, "tasks"}


@pytest.mark.parametrize(
    ("stage", "section"), [(spec.name, section) for spec in STAGE_SPECS for section in spec.sections]
)
def test_each_declared_section_changes_the_key(stage: str, section: str) -> None:
    """Changing a section a stage declares changes that stage's key."""
    # simulate reads the labeling rule only when teams stop once decided
    sequential = "curtail" if (stage, section) == ("simulate", "labeling") else "none"
    base = stage_key_parts(parse_config(base_raw(sequential)), stage)
    assert stage_key_parts(changed(change_of(stage, section), sequential), stage) != base


@pytest.mark.parametrize(
    ("stage", "section"),
    [(spec.name, section) for spec in STAGE_SPECS for section in CHANGES if section not in spec.sections],
)
def test_undeclared_sections_leave_the_key_alone(stage: str, section: str) -> None:
    """A section a stage does not declare never reruns it (its stale cache entry is still right)."""
    assert stage_key_parts(changed(CHANGES[section]), stage) == stage_key_parts(
        parse_config(base_raw()), stage
    )


@pytest.mark.parametrize(
    "change",
    [
        set_path("runner", value={"kind": "processes", "workers": 3}),
        set_path("data_dir", value="elsewhere"),
        set_path("sim", "workers", value=4),
    ],
    ids=["runner", "data_dir", "sim.workers"],
)
def test_how_a_run_is_executed_is_in_no_key(change: Callable[[dict], None]) -> None:
    """Runners, workers and the data folder change no stage's key: results are the same."""
    config = changed(change)
    for stage in STAGES:
        assert stage_key_parts(config, stage) == stage_key_parts(parse_config(base_raw()), stage), stage


def test_sample_and_simulate_ignore_thresholds_and_simulate_ignores_sampling_rules() -> None:
    """A threshold changes the label key but neither trial key; n_samples reaches sample only."""
    threshold, n_samples = changed(DEFAULT_TASK_CHANGE), changed(TASK_CHANGES["sample"])
    base = parse_config(base_raw())
    for stage in ("sample", "simulate"):
        assert stage_key_parts(threshold, stage) == stage_key_parts(base, stage), stage
    assert stage_key_parts(n_samples, "simulate") == stage_key_parts(base, "simulate")
    assert stage_key_parts(threshold, "label") != stage_key_parts(base, "label")


def test_teams_that_stop_once_decided_make_simulate_read_thresholds_and_the_rule() -> None:
    """With a sequential mode, how many trials a team gets depends on its threshold and the rule."""
    base = parse_config(base_raw("curtail"))
    for change in (DEFAULT_TASK_CHANGE, CHANGES["labeling"]):
        assert stage_key_parts(changed(change, "curtail"), "simulate") != stage_key_parts(base, "simulate")


def test_the_label_key_follows_the_trial_cap() -> None:
    """sim.trials is a sequential rule's N, so it reaches the label stage's key."""
    base = parse_config(base_raw())
    more = changed(set_path("sim", "trials", value=3))
    assert stage_key_parts(more, "label") != stage_key_parts(base, "label")


def test_each_stage_key_covers_its_code() -> None:
    """The code part is the digest of exactly the declared modules, and the stage's name is in it."""
    config = parse_config(base_raw())
    for spec in STAGE_SPECS:
        parts = stage_key_parts(config, spec.name)
        assert parts["stage"] == spec.name
        assert parts["code"] == pipeline.code_digest(spec.code) != pipeline.code_digest(spec.code[1:])
        extra = ["sim_trials"] if spec.name == "label" else []  # a sequential rule's N
        # with sequential: none, simulate leaves the labeling rule out (every trial runs)
        sections = [s for s in spec.sections if (spec.name, s) != ("simulate", "labeling")]
        assert list(parts["config"]) == [*sections, *extra]


def test_key_parts_do_not_touch_the_config() -> None:
    """Building a key leaves the config as it was (the sample and simulate filters work on a copy)."""
    config = parse_config(base_raw())
    before = copy.deepcopy(config.model_dump(mode="json"))
    for stage in STAGES:
        stage_key_parts(config, stage)
    assert config.model_dump(mode="json") == before


# --- real reruns: as few pipeline runs as show it (each costs a Prefect run) --------------------------

# A `--set` per first stage that reads it (sample's sections and learn's `learning` are covered by
# tests/flows/test_flows.py): stages before it come from the cache, it runs again.
RERUNS = [
    ("simulate", {"sim.dt_s": 0.25}),
    ("label", {"labeling.min_probability": 0.5}),
    ("allocate", {"allocation.time_weight": 2.0}),
]


@pytest.mark.slow
def test_a_set_reruns_its_first_stage_and_keeps_earlier_ones(tmp_path: Path, prefect_harness: None) -> None:
    """Each override reruns the first stage declaring its section and every later stage declaring it.

    The overrides pile up, so the stages before each one saw the same config in the run before.
    """
    from flows.pipeline import capreq_pipeline

    config = tiny_config(tmp_path, allocation=dict(ALLOCATION), labeling={"sequential": "none"})
    first = {r["stage"]: r["status"] for r in capreq_pipeline(config)}
    assert set(first.values()) == {"ran"}
    overrides: dict = {}
    for stage, override in RERUNS:
        before = apply_overrides(config, overrides)
        overrides = {**overrides, **override}
        section = next(iter(override)).split(".")[0]
        rows = {r["stage"]: r["status"] for r in capreq_pipeline(config, overrides=overrides)}
        at = STAGES.index(stage)
        assert all(rows[s] == "cached" for s in STAGES[:at]), (override, rows)
        for spec in STAGE_SPECS[at:]:
            if section in spec.sections:
                assert rows[spec.name] == "ran", (override, spec.name, rows)
        assert stage_key_parts(apply_overrides(config, overrides), stage) != stage_key_parts(before, stage)
