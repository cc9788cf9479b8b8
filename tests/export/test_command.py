"""`capreq export` writes each format with the fleet it is given and names bad input with exit status 2."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from capreq.allocate import paper_model
from capreq.cli import app
from capreq.config import load_config
from capreq.export import read_export
from tests.helpers import CASE_STUDY


def model_json(tmp_path: Path) -> Path:
    """The paper's tables as an experiment's model.json."""
    path = tmp_path / "model.json"
    paper_model(load_config(CASE_STUDY)).to_json(path)
    return path


def test_the_fleet_comes_from_the_config_or_the_plan(tmp_path: Path) -> None:
    model = model_json(tmp_path)
    run = CliRunner().invoke(app, ["export", str(model), "--format", "itags", "--config", str(CASE_STUDY)])
    assert run.exit_code == 0, run.output
    assert read_export(tmp_path / "model.itags.json", "itags").fleet == (4, 4, 4, 4, 4)
    report = tmp_path / "allocation_report.json"
    report.write_text('{"routes": [[1, [5, 0, 6]], [4, [5, 2, 6]], [4, [5, 3, 6]]]}')
    out = tmp_path / "plan.mps"
    run = CliRunner().invoke(app, ["export", str(model), "-f", "lp", "-o", str(out), "--plan", str(report)])
    assert run.exit_code == 0, run.output
    assert f"wrote {out}" in run.output
    assert read_export(out, "lp").fleet == (0, 1, 0, 0, 2)


def test_bad_input_is_named_with_exit_status_2(tmp_path: Path) -> None:
    runner = CliRunner()
    missing = runner.invoke(app, ["export", str(tmp_path / "none.json"), "--format", "json"])
    assert missing.exit_code == 2 and "none.json: model file not found" in missing.output
    bad_format = runner.invoke(app, ["export", str(model_json(tmp_path)), "--format", "csv"])
    assert bad_format.exit_code == 2 and "unknown format 'csv'" in bad_format.output
    report = tmp_path / "report.json"
    report.write_text('{"routes": [[9, [5, 0, 6]]]}')
    bad_plan = runner.invoke(app, ["export", str(model_json(tmp_path)), "-f", "json", "--plan", str(report)])
    assert bad_plan.exit_code == 2 and "routes[0] uses agent type 9" in bad_plan.output
    assert "Traceback" not in missing.output + bad_format.output + bad_plan.output
