"""Provenance and freshness: what each stage's artifacts were made from, and which stage is stale."""

from __future__ import annotations

from pathlib import Path

import pytest

from capreq.errors import DataError
from capreq.pipeline import (
    StaleArtifactError,
    read_provenance,
    record_provenance,
    require_fresh,
    stage_outputs,
    stale_stages,
    upstream_stages,
)


def learned_folder(folder: Path) -> Path:
    """A folder whose trials were imported, then labelled and learned (every stage recorded)."""
    (folder / "trials.parquet").write_bytes(b"trials of the rig")
    record_provenance(folder, "simulate", by="capreq import-trials", inputs={})
    (folder / "labels.parquet").write_bytes(b"labels of those trials")
    record_provenance(folder, "label", by="capreq import-trials --learn")
    (folder / "model.json").write_text('{"A": "learned from those labels"}')
    record_provenance(folder, "learn", by="capreq import-trials --learn")
    return folder


def test_a_stage_task_records_its_provenance_and_returns_what_it_did(tmp_path: Path) -> None:
    (tmp_path / "trials.parquet").write_bytes(b"trials")
    (tmp_path / "labels.parquet").write_bytes(b"labels")
    result = stage_outputs(tmp_path, "label")
    # what the task returns (and what the next stage's cache key hashes) keeps its three keys
    assert sorted(result) == ["digests", "paths", "stage"]
    record = read_provenance(tmp_path, "label")
    assert record is not None and record["by"] == "capreq run"
    assert record["outputs"] == result["digests"]
    assert list(record["inputs"]) == ["trials"]


def test_trials_imported_again_make_the_labels_and_the_model_stale_from_the_label_stage(
    tmp_path: Path,
) -> None:
    folder = learned_folder(tmp_path)
    assert stale_stages(folder, ["model"]) == []
    assert require_fresh(folder, ["model"]) is None
    (folder / "trials.parquet").write_bytes(b"other trials")
    record_provenance(folder, "simulate", by="capreq import-trials", inputs={})
    stale = stale_stages(folder, ["model"])
    assert [(s.stage, s.changed, s.changed_by) for s in stale] == [
        ("label", ("trials",), "capreq import-trials"),
        ("learn", ("trials",), "capreq import-trials"),
    ]
    with pytest.raises(StaleArtifactError) as caught:
        require_fresh(folder, ["model"], config="rig.yaml")
    message = str(caught.value)
    assert isinstance(caught.value, DataError)
    assert f"{folder / 'model.json'} is stale" in message
    assert "earlier trials.parquet (capreq import-trials has replaced it since)" in message
    assert "capreq run rig.yaml --from label" in message and "--allow-stale" in message
    warning = require_fresh(folder, ["model"], allow_stale=True)
    assert warning is not None and warning.startswith("warning:") and "--from label" in warning


def test_labels_made_again_without_learning_make_only_the_model_stale(tmp_path: Path) -> None:
    folder = learned_folder(tmp_path)
    (folder / "labels.parquet").write_bytes(b"labels under another rule")
    record_provenance(folder, "label", by="capreq run")
    assert [(s.stage, s.changed) for s in stale_stages(folder, ["model"])] == [("learn", ("labels",))]
    assert stale_stages(folder, ["labels"]) == []


def test_a_plan_made_before_the_model_was_learned_again_is_stale_from_allocate(tmp_path: Path) -> None:
    folder = learned_folder(tmp_path)
    (folder / "plan.parquet").write_bytes(b"a plan")
    record_provenance(folder, "allocate", by="capreq run")
    (folder / "model.json").write_text('{"A": "learned again"}')
    record_provenance(folder, "learn", by="capreq run")
    assert [s.stage for s in stale_stages(folder, ["plan"])] == ["allocate"]
    assert stale_stages(folder, ["model"]) == []
    with pytest.raises(StaleArtifactError, match=r"plan.parquet is stale: .* earlier model.json"):
        require_fresh(folder, ["model", "plan"])


def test_an_artifact_rewritten_by_something_that_records_nothing_has_no_known_provenance(
    tmp_path: Path,
) -> None:
    folder = learned_folder(tmp_path)
    (folder / "trials.parquet").write_bytes(b"other trials")
    (folder / "model.json").write_text('{"A": "edited by hand"}')
    # the learn record no longer describes the model on disk: not called stale (the label stage is)
    assert [s.stage for s in stale_stages(folder, ["model"])] == ["label"]
    assert require_fresh(tmp_path / "nothing recorded", ["model"]) is None


def test_upstream_stages_follow_what_each_stage_reads() -> None:
    assert upstream_stages(["labels"]) == ["sample", "simulate", "label"]
    assert upstream_stages(["execution"]) == ["sample", "simulate", "label", "learn", "allocate", "execute"]


def test_kept_imported_trials_are_recorded_as_made_from_their_file_not_the_teams(tmp_path: Path) -> None:
    (tmp_path / "teams.parquet").write_bytes(b"teams")
    (tmp_path / "trials.parquet").write_bytes(b"imported trials")
    (tmp_path / "trials_source.json").write_text('{"source": "imported"}')
    stage_outputs(tmp_path, "simulate")
    record = read_provenance(tmp_path, "simulate")
    assert record is not None and record["inputs"] == {}
    (tmp_path / "teams.parquet").write_bytes(b"teams sampled again")
    assert stale_stages(tmp_path, ["trials"]) == []
