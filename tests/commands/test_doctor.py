"""`capreq doctor` on a healthy experiment, a damaged one, and bad input."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from capreq.cli import app
from capreq.commands._doctor import check_experiment
from tests.helpers import raw_config


@pytest.fixture(scope="module")
def imported(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A tiny experiment with imported trials (and their recorded source), and its config."""
    root = tmp_path_factory.mktemp("doctor")
    config = root / "config.yaml"
    config.write_text(yaml.safe_dump(raw_config(data_dir=str(root / "data"))))
    rig = root / "rig.csv"
    rig.write_text("task,team,trial,completion_s\nexplore,1-0,0,50\npick_light,0-1,0,30\n")
    result = CliRunner().invoke(app, ["import-trials", str(rig), str(config)])
    assert result.exit_code == 0, result.output
    return config, root / "data" / "tiny"


def test_a_healthy_experiment_checks_out_from_its_config(imported: tuple[Path, Path]) -> None:
    config, _ = imported
    result = CliRunner().invoke(app, ["doctor", str(config)])
    assert result.exit_code == 0, result.output
    assert "everything checks out" in result.output
    assert "imported from rig.csv" in result.output


def test_damage_is_named_and_exits_1(imported: tuple[Path, Path], tmp_path: Path) -> None:
    _, exp_dir = imported
    broken = tmp_path / "tiny"
    broken.mkdir()
    (broken / "labels.parquet").write_bytes(b"not parquet")
    (broken / "trials.parquet").write_bytes((exp_dir / "trials.parquet").read_bytes())
    (broken / ".model.json.0123abcd.tmp").write_text("{")
    rows = {(r.check, r.target): r for r in check_experiment(broken)}
    assert rows[("opens", "labels.parquet")].status == "PROBLEM"
    assert rows[("opens", "trials.parquet")].status == "ok"
    assert rows[("temporaries", ".model.json.0123abcd.tmp")].status == "PROBLEM"
    assert rows[("trials source", "trials_source.json")].detail.startswith("not recorded")
    result = CliRunner().invoke(app, ["doctor", str(broken)])
    assert result.exit_code == 1, result.output
    assert "3 problem(s)" in result.output


def test_an_edited_artifact_no_longer_matches_its_cache_record(tmp_path: Path) -> None:
    import base64
    import json
    import pickle

    from capreq.io import file_digest

    (tmp_path / "labels.parquet").write_bytes(b"PAR1")
    record = {"stage": "label", "paths": {}, "digests": {"labels": file_digest(tmp_path / "labels.parquet")}}
    (tmp_path / ".cache").mkdir()
    blob = base64.b64encode(pickle.dumps(record)).decode()
    (tmp_path / ".cache" / "key").write_text(json.dumps({"metadata": {}, "result": blob}))
    assert [r.status for r in check_experiment(tmp_path) if r.check == "digests"] == ["ok"]
    (tmp_path / "labels.parquet").write_bytes(b"PAR1 edited")
    (row,) = [r for r in check_experiment(tmp_path) if r.check == "digests"]
    assert row.status == "PROBLEM" and "labels" in row.detail


def test_bad_input_exits_2(tmp_path: Path) -> None:
    for target in (tmp_path / "nothing-here", tmp_path):
        result = CliRunner().invoke(app, ["doctor", str(target)])
        assert result.exit_code == 2, result.output
        assert "error:" in result.output


def cache_record(exp_dir: Path, key: str, result: dict) -> None:
    """A stage's result stored as Prefect stores it in .cache/ (a pickled dict in base64 JSON)."""
    import base64
    import json
    import pickle

    (exp_dir / ".cache").mkdir(exist_ok=True)
    blob = base64.b64encode(pickle.dumps(result)).decode()
    (exp_dir / ".cache" / key).write_text(json.dumps({"metadata": {}, "result": blob}))


def test_casestudy_after_a_run_leaves_no_digest_problem(tmp_path: Path) -> None:
    from capreq.config import load_config
    from tasks.label import label
    from tasks.learn import learn
    from tests.commands.test_trials import tiny_config

    path = tiny_config(tmp_path)
    assert CliRunner().invoke(app, ["simulate", str(path), "--no-logs"]).exit_code == 0
    config = load_config(path)
    exp_dir = config.experiment_dir()
    for stage in (label, learn):  # the pipeline's stages, their results cached as a run caches them
        cache_record(exp_dir, stage.name, stage.fn(config, str(exp_dir), {}))
    assert CliRunner().invoke(app, ["doctor", str(exp_dir)]).exit_code == 0
    study = CliRunner().invoke(app, ["casestudy", str(path), "--set", "learning.alpha_a=0.5"])
    assert study.exit_code == 0, study.output
    rows = {(r.check, r.target): r for r in check_experiment(exp_dir)}
    assert rows[("digests", "learn")].status == "ok"
    assert rows[("digests", "learn")].detail.startswith("rewritten by capreq casestudy after the cached run")
    assert rows[("fresh", "learn")].status == "ok"
    result = CliRunner().invoke(app, ["doctor", str(exp_dir)])
    assert result.exit_code == 0, result.output
    # a change no capreq command recorded is still a problem
    (exp_dir / "model.json").write_text((exp_dir / "model.json").read_text().replace("1.0", "2.0"))
    rows = {(r.check, r.target): r for r in check_experiment(exp_dir)}
    assert rows[("digests", "learn")].status == "PROBLEM"
    assert rows[("fresh", "learn")].status == "unknown"
