"""A model older than its trials is never used silently: every reader refuses it, naming the stage to rerun.

The real-rig loop on configs/rig_template.yaml: trials imported and learned, then imported again
without --learn. `allocate`, `execute`, `export`, `view` and `figures` refuse the stale model (exit 2,
one line), or with --allow-stale warn; `doctor` reports it; learning again makes it fresh.
"""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from typer.testing import CliRunner

from capreq.cli import app
from capreq.commands._doctor import check_experiment
from tests.commands.test_rig import TEMPLATE, write_rig_trials

RERUN = f"capreq run {TEMPLATE} --from label"


@pytest.fixture
def stale_rig(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The rig's experiment after `import-trials --learn`, then trials imported again without --learn."""
    monkeypatch.chdir(tmp_path)  # the template's data_dir is data/, relative to where capreq runs
    write_rig_trials(tmp_path / "rig.csv")
    learned = CliRunner().invoke(app, ["import-trials", "rig.csv", str(TEMPLATE), "--learn"])
    assert learned.exit_code == 0, learned.output
    rows = list(csv.reader((tmp_path / "rig.csv").open()))
    rows[1][3] = "55.5"  # the rig ran one trial again: a new time where it had not finished
    with (tmp_path / "new.csv").open("w", newline="") as handle:
        csv.writer(handle).writerows(rows)
    again = CliRunner().invoke(app, ["import-trials", "new.csv", str(TEMPLATE), "--force"])
    assert again.exit_code == 0, again.output
    assert "model.json is stale" in again.output and "--from label" in again.output
    return tmp_path / "data" / "rig_template"


def refused(words: list[str]) -> str:
    """The output of a command that must refuse the stale model: exit 2, one named line."""
    result = CliRunner().invoke(app, words)
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    return " ".join(result.output.split())


@pytest.mark.parametrize(
    "words",
    [
        ["allocate", str(TEMPLATE)],
        ["execute", str(TEMPLATE), "--seeds", "2"],
        ["view", "model", "-c", str(TEMPLATE)],
    ],
    ids=["allocate", "execute", "view-model"],
)
def test_a_command_that_reads_the_model_refuses_it_naming_the_stage_to_rerun(
    stale_rig: Path, words: list[str]
) -> None:
    line = refused(words)
    assert "model.json is stale: it was made from an earlier trials.parquet" in line
    assert "capreq import-trials has replaced it since" in line
    assert RERUN in line and "--allow-stale" in line


def test_export_and_figures_refuse_the_stale_model_and_write_nothing(stale_rig: Path) -> None:
    out = stale_rig.parent / "exported.json"
    line = refused(["export", str(stale_rig / "model.json"), "--format", "json", "--out", str(out)])
    assert "model.json is stale" in line and "--from label" in line
    assert not out.exists()
    line = refused(["figures", str(stale_rig), "--config", str(TEMPLATE)])
    assert "model.json is stale" in line
    assert not (stale_rig / "report").exists()


def test_allow_stale_plans_with_the_old_model_and_says_so(stale_rig: Path) -> None:
    result = CliRunner().invoke(app, ["allocate", str(TEMPLATE), "--allow-stale"])
    assert result.exit_code == 0, result.output
    assert "warning:" in result.output and "is stale" in result.output
    assert "plan check: ok" in result.output


def test_doctor_reports_the_stale_model_and_learning_again_makes_it_fresh(stale_rig: Path) -> None:
    result = CliRunner().invoke(app, ["doctor", str(TEMPLATE)])
    assert result.exit_code == 1, result.output
    assert "2 problem(s)" in result.output  # the label and the learn stage
    rows = {row.target: row for row in check_experiment(stale_rig, str(TEMPLATE)) if row.check == "fresh"}
    for stage in ("label", "learn"):
        assert rows[stage].status == "PROBLEM"
        assert rows[stage].detail.startswith(
            "stale: capreq import-trials --learn made them from an earlier trials.parquet"
        )
        assert rows[stage].detail.endswith(RERUN)
    assert rows["simulate"].status == "ok"
    learned = CliRunner().invoke(app, ["import-trials", "new.csv", str(TEMPLATE), "--force", "--learn"])
    assert learned.exit_code == 0, learned.output
    assert "is stale" not in learned.output
    assert CliRunner().invoke(app, ["doctor", str(TEMPLATE)]).exit_code == 0
    planned = CliRunner().invoke(app, ["allocate", str(TEMPLATE)])
    assert planned.exit_code == 0 and "warning:" not in planned.output
