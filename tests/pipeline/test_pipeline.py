"""Pipeline bookkeeping without Prefect: stage plans, cache-key parts, digests, batches, overrides."""

from __future__ import annotations

import importlib
import math
from pathlib import Path

import pandas as pd
import pytest

from capreq import pipeline
from capreq.config import absolute_data_dir, apply_overrides, parse_assignments, parse_config
from capreq.errors import ConfigError
from tests.helpers import raw_config


def actions(plans: list[pipeline.StagePlan]) -> dict[str, str]:
    """stage -> action."""
    return {p.stage: p.action for p in plans}


# the smallest valid allocation section of raw_config (every task has a place)
PLACES = {"task_locations": {"explore": [1.0, 1.0], "pick_light": [2.0, 2.0]}}


def test_plan_without_flags_caches_everything_and_skips_allocation_without_a_section() -> None:
    plans = actions(pipeline.plan_run(parse_config(raw_config())))
    assert plans == {
        "sample": "cache",
        "simulate": "cache",
        "label": "cache",
        "learn": "cache",
        "allocate": "skip",
        "execute": "skip",
        "visualize": "cache",
    }


def test_from_forces_that_stage_and_later_ones_only_stops_after_it() -> None:
    config = parse_config(raw_config(allocation=PLACES))
    assert actions(pipeline.plan_run(config, from_stage="learn")) == {
        "sample": "cache",
        "simulate": "cache",
        "label": "cache",
        "learn": "force",
        "allocate": "force",
        "execute": "force",
        "visualize": "force",
    }
    assert actions(pipeline.plan_run(config, only="label")) == {
        "sample": "cache",
        "simulate": "cache",
        "label": "force",
        "learn": "skip",
        "allocate": "skip",
        "execute": "skip",
        "visualize": "skip",
    }


def test_bad_stage_names_and_conflicting_flags_are_named_errors() -> None:
    config = parse_config(raw_config())
    with pytest.raises(ConfigError, match=r"unknown stage 'lern'.*learn"):
        pipeline.plan_run(config, from_stage="lern")
    with pytest.raises(ConfigError, match="exclude each other"):
        pipeline.plan_run(config, from_stage="learn", only="label")
    with pytest.raises(ConfigError, match="needs an `allocation` section"):
        pipeline.plan_run(config, only="allocate")


def test_learning_weights_change_learn_key_but_never_the_trials_key() -> None:
    base = parse_config(raw_config())
    tuned = apply_overrides(base, {"learning.alpha_a": 0.5})
    for stage in ("sample", "simulate", "label"):
        assert pipeline.stage_key_parts(base, stage) == pipeline.stage_key_parts(tuned, stage), stage
    assert pipeline.stage_key_parts(base, "learn") != pipeline.stage_key_parts(tuned, "learn")


def test_thresholds_and_worker_count_leave_the_trials_key_alone_physics_do_not() -> None:
    base = parse_config(raw_config(labeling={"sequential": "none"}))
    key = pipeline.stage_config(base, "simulate")
    more_workers = apply_overrides(base, {"sim.workers": 2})
    raw = raw_config(labeling={"sequential": "none"})
    raw["tasks"][0]["threshold_s"] = 99
    assert pipeline.stage_config(parse_config(raw), "simulate") == key
    # teams that stop once decided (the default, curtail) stop where the threshold says
    curtail = apply_overrides(base, {"labeling.sequential": "curtail"})
    assert pipeline.stage_config(curtail, "simulate") != key
    assert pipeline.stage_config(parse_config(raw), "sample") == pipeline.stage_config(base, "sample")
    assert pipeline.stage_config(more_workers, "simulate") == key
    assert pipeline.stage_config(parse_config(raw), "label") != pipeline.stage_config(base, "label")
    faster = apply_overrides(base, {"sim.dt_s": 0.25})
    assert pipeline.stage_config(faster, "simulate") != key


def test_code_digest_changes_when_a_module_appears_or_its_source_changes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.syspath_prepend(str(tmp_path))
    absent = pipeline.code_digest(["capreq_probe_mod"])
    module = tmp_path / "capreq_probe_mod.py"
    module.write_text("X = 1\n")
    importlib.invalidate_caches()
    first = pipeline.code_digest(["capreq_probe_mod"])
    module.write_text("X = 2\n")
    assert len({absent, first, pipeline.code_digest(["capreq_probe_mod"])}) == 3


def test_digests_missing_and_stale_outputs(tmp_path: Path) -> None:
    assert pipeline.missing_outputs(tmp_path, "label") == ["labels"]
    assert pipeline.artifact_digest(tmp_path / "nothing") is None
    labels = pipeline.artifact_path(tmp_path, "labels")
    labels.write_bytes(b"one")
    result = pipeline.stage_outputs(tmp_path, "label")
    assert result["paths"]["labels"] == str(labels) and result["digests"]["labels"]
    assert pipeline.missing_outputs(tmp_path, "label") == []
    assert pipeline.stale_outputs(tmp_path, result["digests"]) == []
    labels.write_bytes(b"two")
    assert pipeline.stale_outputs(tmp_path, result["digests"]) == ["labels"]
    labels.unlink()
    assert pipeline.stale_outputs(tmp_path, result["digests"]) == ["labels"]


def test_folder_digest_covers_every_file(tmp_path: Path) -> None:
    rec = pipeline.artifact_path(tmp_path, "recordings")
    rec.mkdir()
    assert pipeline.artifact_digest(rec) is None  # an empty folder is no artifact
    (rec / "a.rrd").write_bytes(b"1")
    first = pipeline.artifact_digest(rec)
    (rec / "b.rrd").write_bytes(b"2")
    assert pipeline.artifact_digest(rec) not in (None, first)


def test_required_inputs_drop_what_a_config_never_produces() -> None:
    without = parse_config(raw_config())
    assert pipeline.required_inputs(without, "visualize") == ["trials", "labels", "model", "label_table"]
    with_alloc = parse_config(raw_config(allocation=PLACES))
    assert "plan" in pipeline.required_inputs(with_alloc, "visualize")
    assert pipeline.producer("model") == "learn"


def test_team_batches_cover_every_row_once_and_mix_tasks() -> None:
    teams = pd.DataFrame({"task": ["a"] * 6 + ["b"] * 4, "team_id": [str(i) for i in range(10)]})
    batches = pipeline.team_batches(teams, 3)
    assert len(batches) == 3
    assert sorted(pd.concat(batches)["team_id"]) == sorted(teams["team_id"])
    assert all(set(b["task"]) == {"a", "b"} for b in batches)
    assert len(pipeline.team_batches(teams, 50)) == 10  # never an empty batch
    assert all(x.equals(y) for x, y in zip(pipeline.team_batches(teams, 3), batches, strict=True))


def test_overrides_are_typed_validated_and_can_open_an_unset_section() -> None:
    config = parse_config(raw_config())
    assert parse_assignments(["learning.alpha_a=0.5", "sim.log_traces=true", "experiment=x2"]) == {
        "learning.alpha_a": 0.5,
        "sim.log_traces": True,
        "experiment": "x2",
    }
    with pytest.raises(ConfigError, match="key=value"):
        parse_assignments(["learning.alpha_a"])
    with pytest.raises(ConfigError, match=r"learning\.alpha_b"):
        apply_overrides(config, {"learning.alpha_b": -1})
    with pytest.raises(ConfigError, match="not a section"):
        apply_overrides(config, {"seed.x": 1})
    opened = apply_overrides(config, {"allocation.task_locations": PLACES["task_locations"]})
    assert opened.allocation is not None and config.allocation is None
    assert opened.allocation.model_dump() == PLACES  # the section as written
    with pytest.raises(ConfigError, match=r"allocation\.team_cap: Extra inputs"):
        apply_overrides(opened, {"allocation.team_cap": 3})


def test_absolute_data_dir_resolves_relative_paths_only(tmp_path: Path) -> None:
    config = parse_config(raw_config())
    moved = absolute_data_dir(config, tmp_path)
    assert moved.experiment_dir() == (tmp_path / "data" / "tiny").resolve()
    assert absolute_data_dir(moved, "/elsewhere").data_dir == moved.data_dir


def test_table_rows_and_matrix_markdown_for_prefect_artifacts() -> None:
    df = pd.DataFrame({"task": ["t1", "t2"], "value": [1.5, math.nan], "n": pd.array([1, 2], dtype="int64")})
    rows = pipeline.table_rows(df)
    assert rows == [{"task": "t1", "value": 1.5, "n": 1}, {"task": "t2", "value": None, "n": 2}]
    assert type(rows[0]["n"]) is int
    long = pd.DataFrame(
        {
            "capability": ["P", "P", "M", "M"],
            "agent_type": ["a", "b", "a", "b"],
            "value": [0.5, 1.0, 0.0, 0.25],
        }
    )
    text = pipeline.matrix_markdown(long, "capability", "agent_type", title="A")
    assert "| capability | a | b |" in text
    assert "| P | 0.500 | 1.000 |" in text and "| M | 0.000 | 0.250 |" in text
    assert pipeline.artifact_key("paper_case_study", "label table") == "paper-case-study-label-table"


def test_run_summary_rows_keep_order() -> None:
    summary = pipeline.RunSummary()
    summary.add(pipeline.StageRecord("sample", "cached", 0.1, "data/x/teams.parquet"))
    summary.add(pipeline.StageRecord("simulate", "ran", 2.0, "data/x/trials.parquet", "missing trials"))
    assert [r["stage"] for r in summary.rows()] == ["sample", "simulate"]
    assert summary.rows()[1]["status"] == "ran" and summary.total_seconds() >= 0
