"""`capreq import-trials` loses nothing and says what it wrote: --learn refuses before writing,
--append keeps both origins, --out is held to Parquet; the shipped example table works as printed."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from capreq.cli import app
from tests.commands.test_rig import TEMPLATE, write_rig_trials
from tests.commands.test_trials import tiny_config
from tests.commands.test_writers import folder
from tests.helpers import REPO

EXAMPLE = REPO / "configs" / "rig_trials_example.csv"


@pytest.fixture
def rig(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A folder to run the rig template from (its data_dir is data/), with the made-up trials."""
    monkeypatch.chdir(tmp_path)
    write_rig_trials(tmp_path / "rig.csv")
    return tmp_path


def no_valid_heavy_team(rig: Path) -> Path:
    """The rig's trials with every fetch_heavy trial unfinished: learning must refuse them."""
    lines = (rig / "rig.csv").read_text().splitlines()
    kept = [re.sub(r",[0-9.]+$", ",", line) if line.startswith("fetch_heavy,") else line for line in lines]
    path = rig / "no_heavy.csv"
    path.write_text("\n".join(kept) + "\n")
    return path


def test_learn_refuses_before_writing_anything_into_a_new_experiment(rig: Path) -> None:
    result = CliRunner().invoke(
        app, ["import-trials", str(no_valid_heavy_team(rig)), str(TEMPLATE), "--learn"]
    )
    assert result.exit_code == 2, result.output
    assert "task 'fetch_heavy': none of its" in result.output and "Traceback" not in result.output
    exp_dir = rig / "data" / "rig_template"
    assert not exp_dir.exists() or folder(exp_dir) == {}  # no trials, no labels, no source


def test_learn_refuses_before_replacing_anything_of_an_experiment(rig: Path) -> None:
    assert CliRunner().invoke(app, ["import-trials", "rig.csv", str(TEMPLATE), "--learn"]).exit_code == 0
    exp_dir = rig / "data" / "rig_template"
    before = folder(exp_dir)
    bad = str(no_valid_heavy_team(rig))
    for extra in (["--force"], ["--append"]):
        result = CliRunner().invoke(app, ["import-trials", bad, str(TEMPLATE), "--learn", *extra])
        assert result.exit_code == 2, result.output
        assert folder(exp_dir) == before  # the trials, labels, model and their records as they were


def test_append_into_a_simulated_experiment_records_both_origins(tmp_path: Path) -> None:
    config = tiny_config(tmp_path)
    assert CliRunner().invoke(app, ["simulate", str(config), "--no-logs"]).exit_code == 0
    exp_dir = tmp_path / "data" / "tiny"
    simulated = len(pd.read_parquet(exp_dir / "trials.parquet"))
    more = tmp_path / "results.csv"
    more.write_text("task,team,trial,completion_s\nlook,1-0,7,5.0\nfetch,0-1,7,9.0\n")
    result = CliRunner().invoke(app, ["import-trials", str(more), str(config), "--append"])
    assert result.exit_code == 0, result.output
    record = json.loads((exp_dir / "trials_source.json").read_text())
    assert [(o["source"], o["trials"]) for o in record["origins"]] == [
        ("simulated", simulated),
        ("imported", 2),
    ]
    assert record["origins"][1]["file"] == str(more.resolve())
    doctor = CliRunner().invoke(app, ["doctor", str(exp_dir)])
    assert doctor.exit_code == 0, doctor.output
    said = " ".join(doctor.output.split())
    assert f"simulated ({simulated} trials) and imported from results.csv (2 trials)" in said
    # the appended rig trials are never simulated over
    again = CliRunner().invoke(app, ["simulate", str(config)])
    assert again.exit_code == 2 and f"simulated ({simulated} trials) and imported" in again.output


@pytest.mark.parametrize("name", ["model.json", "labels.parquet", "trials.csv"])
def test_out_must_be_a_parquet_file_of_its_own_name(rig: Path, name: str) -> None:
    target = rig / "data" / "rig_template" / name
    target.parent.mkdir(parents=True)
    target.write_bytes(b"kept")
    result = CliRunner().invoke(
        app, ["import-trials", "rig.csv", str(TEMPLATE), "--out", str(target), "--force"]
    )
    assert result.exit_code == 2, result.output
    said = " ".join(result.output.split())
    assert "--out" in said and name in said and "Parquet trials table" in said
    assert target.read_bytes() == b"kept"


def test_the_shipped_example_table_is_the_recipe_of_docs_rig(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    recipe = re.search(r"```python\n(.*?)```", (REPO / "docs" / "rig.md").read_text(), re.DOTALL)
    assert recipe is not None
    (tmp_path / "configs").mkdir()
    (tmp_path / "data").mkdir()
    shutil.copy(TEMPLATE, tmp_path / "configs")
    monkeypatch.chdir(tmp_path)
    exec(recipe.group(1), {})  # the page's own code, as a reader runs it
    assert (tmp_path / "data" / "rig_trials.csv").read_bytes() == EXAMPLE.read_bytes()


def test_the_readme_import_command_works_as_printed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "configs").mkdir()
    shutil.copy(TEMPLATE, tmp_path / "configs")
    shutil.copy(EXAMPLE, tmp_path / "configs")
    monkeypatch.chdir(tmp_path)  # as from the repository root
    words = ["import-trials", "configs/rig_trials_example.csv", "configs/rig_template.yaml", "--learn"]
    result = CliRunner().invoke(app, words)
    assert result.exit_code == 0, result.output
    assert "20 of 25 teams valid" in result.output
    assert (tmp_path / "data" / "rig_template" / "model.json").is_file()


def test_labels_oc_says_what_its_table_means(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["labels-oc", str(tiny_config(tmp_path))])
    assert result.exit_code == 0, result.output
    first = result.output.splitlines()[0]
    assert first.startswith("Each row is a team whose trials succeed with probability p")
    assert "labels it valid" in first and "E[trials]" in first
