"""The allocate stage refuses a model older than the trials or labels it came from."""

from __future__ import annotations

from pathlib import Path

import pytest

from capreq.config import load_config
from capreq.pipeline import StaleArtifactError, record_provenance
from tasks.allocate import allocate


def test_the_allocate_stage_refuses_a_stale_model_before_planning(tmp_path: Path) -> None:
    (tmp_path / "trials.parquet").write_bytes(b"trials of the rig")
    record_provenance(tmp_path, "simulate", by="capreq import-trials", inputs={})
    (tmp_path / "labels.parquet").write_bytes(b"labels of those trials")
    record_provenance(tmp_path, "label", by="capreq import-trials --learn")
    (tmp_path / "model.json").write_text('{"A": "learned from those labels"}')
    record_provenance(tmp_path, "learn", by="capreq import-trials --learn")
    (tmp_path / "trials.parquet").write_bytes(b"trials imported again, not learned from")
    record_provenance(tmp_path, "simulate", by="capreq import-trials", inputs={})
    config = load_config("configs/paper_case_study.yaml")
    with pytest.raises(StaleArtifactError, match=r"model\.json is stale"):
        allocate.fn(config, str(tmp_path), {})
    assert not (tmp_path / "plan.parquet").exists()
