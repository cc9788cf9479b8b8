"""Known answers the mutation run found missing in the artifact digests, provenance and code digests."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from capreq.config import example_config
from capreq.io import file_digest, object_digest
from capreq.pipeline._digests import (
    _imported,
    artifact_digest,
    code_digest,
    current_digests,
    provenance_path,
    record_provenance,
    stage_config,
    stage_outputs,
    stale_outputs,
)


def test_a_folder_digest_covers_its_visible_files_by_relative_name(tmp_path: Path) -> None:
    folder = tmp_path / "report"
    assert artifact_digest(folder) is None  # missing
    folder.mkdir()
    assert artifact_digest(folder) is None  # empty
    (folder / ".hidden").write_text("x")
    assert artifact_digest(folder) is None  # hidden files are no content
    (folder / "sub").mkdir()
    (folder / "sub" / "a.txt").write_text("a")
    (folder / "b.txt").write_text("b")
    expected = [
        ["b.txt", file_digest(folder / "b.txt")],
        ["sub/a.txt", file_digest(folder / "sub" / "a.txt")],
    ]
    assert artifact_digest(folder) == object_digest(expected)
    assert artifact_digest(folder / "b.txt") == file_digest(folder / "b.txt")


def test_current_and_stale_outputs_compare_what_is_on_disk(tmp_path: Path) -> None:
    (tmp_path / "plan.parquet").write_bytes(b"plan")
    now = current_digests(tmp_path, ["plan", "routes"])
    assert now == {"plan": file_digest(tmp_path / "plan.parquet"), "routes": None}
    assert stale_outputs(tmp_path, now) == []
    (tmp_path / "plan.parquet").write_bytes(b"another plan")
    (tmp_path / "routes.parquet").write_bytes(b"routes")
    assert stale_outputs(tmp_path, now) == ["plan", "routes"]


def test_a_stage_output_records_its_provenance(tmp_path: Path) -> None:
    (tmp_path / "trials.parquet").write_bytes(b"trials")
    (tmp_path / "labels.parquet").write_bytes(b"labels")
    result = stage_outputs(tmp_path, "label")
    digest = file_digest(tmp_path / "labels.parquet")
    assert result == {
        "stage": "label",
        "paths": {"labels": str(tmp_path / "labels.parquet")},
        "digests": {"labels": digest},
    }
    path = provenance_path(tmp_path, "label")
    assert path == tmp_path / "provenance" / "label.json"
    assert json.loads(path.read_text()) == {
        "stage": "label",
        "by": "capreq run",
        "inputs": {"trials": file_digest(tmp_path / "trials.parquet")},
        "outputs": {"labels": digest},
    }


@pytest.mark.parametrize(
    ("record", "imported"),
    [
        ('{"source": "imported"}', True),
        ('{"source": "simulated"}', False),
        ('["imported"]', False),
        ("not json", False),
        (None, False),
    ],
)
def test_imported_trials_are_read_from_their_source_record(
    tmp_path: Path, record: str | None, imported: bool
) -> None:
    if record is not None:
        (tmp_path / "trials_source.json").write_text(record)
    assert _imported(tmp_path) is imported
    (tmp_path / "teams.parquet").write_bytes(b"teams")
    stage_outputs(tmp_path, "simulate")
    inputs = json.loads(provenance_path(tmp_path, "simulate").read_text())["inputs"]
    assert inputs == ({} if imported else {"teams": file_digest(tmp_path / "teams.parquet")})


def test_given_digests_are_recorded_as_given(tmp_path: Path) -> None:
    record = record_provenance(
        tmp_path, "label", by="capreq label", inputs={"trials": "t"}, outputs={"labels": "l"}
    )
    assert record == {
        "stage": "label",
        "by": "capreq label",
        "inputs": {"trials": "t"},
        "outputs": {"labels": "l"},
    }


def test_the_config_parts_of_each_stage() -> None:
    config = example_config()
    sample = stage_config(config, "sample")  # which teams to try: no kinds, no thresholds
    assert [sorted(task) for task in sample["tasks"]] == [
        ["allowed_types", "n_samples", "name", "required_any"]
    ] * 2
    simulate = stage_config(config, "simulate")
    assert "labeling" in simulate and "workers" not in simulate["sim"]
    assert simulate["sim"]["trials"] == config.sim.trials
    fixed = stage_config(example_config(labeling={"sequential": "none"}), "simulate")
    assert "labeling" not in fixed
    assert fixed["tasks"] == [{"name": "look", "kind": "explore"}, {"name": "fetch", "kind": "pick_light"}]
    label = stage_config(config, "label")
    assert label["sim_trials"] == config.sim.trials and "sim" not in label
    learn = stage_config(config, "learn")
    assert "sim_trials" not in learn and learn["tasks"][0]["threshold_s"] == 3.5


def test_a_package_digest_follows_its_modules(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    package = tmp_path / "digestpkg"
    (package / "sub").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "sub" / "__init__.py").write_text("")
    (package / "sub" / "leaf.py").write_text("x = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    whole, leaf = code_digest(["digestpkg"]), code_digest(["digestpkg.sub.leaf"])
    assert "digestpkg.sub" not in sys.modules  # found without importing it
    assert len(whole) == 64 and whole != leaf
    (package / "sub" / "leaf.py").write_text("x = 2\n")
    assert code_digest(["digestpkg.sub.leaf"]) != leaf and code_digest(["digestpkg"]) != whole
    changed = code_digest(["digestpkg"])
    (package / "sub" / "new.py").write_text("")
    assert code_digest(["digestpkg"]) != changed
    assert code_digest(["digestpkg.sub.leaf.deeper"]) == code_digest(["digestpkg.sub.leaf.deeper"])
    assert code_digest(["digestpkg.missing"]) != code_digest(["digestpkg.other"])  # names count
    assert code_digest(["digestpkg.missing.deeper"]) != code_digest([])
