"""Trial tables that used to end in a traceback or a silent change get one named DataError."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from capreq.cli import app
from capreq.config import parse_config
from capreq.errors import DataError
from capreq.trials import import_trials, read_table
from tests.helpers import raw_config

CONFIG = parse_config(raw_config())
HEADER = "task,team,trial,completion_s"


def table(tmp_path: Path, *rows: str, header: str = HEADER, name: str = "rig.csv") -> Path:
    """A CSV of trials."""
    path = tmp_path / name
    path.write_text("\n".join([header, *rows]) + "\n")
    return path


@pytest.mark.parametrize(
    ("header", "row", "message"),
    [
        (HEADER, "explore,1-0,1e20,4.0", r"rig.csv: row 1 \(line 2\), column trial: '1e20' is out of range"),
        (HEADER + ",seed", "explore,1-0,0,4.0,-1e30", r"column seed: '-1e30' is out of range"),
        ("task,scout,lifter,trial,completion_s", "explore,1e20,0,0,4.0", r"column scout: '1e20' is out of"),
    ],
)
def test_a_count_trial_or_seed_beyond_int64_is_named(
    tmp_path: Path, header: str, row: str, message: str
) -> None:
    with pytest.raises(DataError, match=message):
        import_trials(table(tmp_path, row, header=header), CONFIG)


@pytest.mark.parametrize("column", ["task", "completion_s", "team_id", "scout", "trial"])
def test_keeping_a_column_the_trials_table_already_has_is_refused(tmp_path: Path, column: str) -> None:
    path = table(tmp_path, "explore,1-0,0,4.0")
    with pytest.raises(
        DataError, match=rf"extra column\(s\) \['{column}'\]: the trials table has them already"
    ):
        import_trials(path, CONFIG, extra_columns=[column])


def test_keeping_a_column_twice_carries_it_once(tmp_path: Path) -> None:
    path = table(tmp_path, "explore,1-0,0,4.0,north", header=HEADER + ",site")
    trials = import_trials(path, CONFIG, extra_columns=["site", "site"])
    assert list(trials.columns).count("site") == 1 and trials["site"].tolist() == ["north"]


def test_a_time_beside_completed_false_is_refused_not_dropped(tmp_path: Path) -> None:
    path = table(tmp_path, "explore,1-0,0,4.0,true", "explore,1-0,1,41.5,false", header=HEADER + ",completed")
    with pytest.raises(
        DataError, match=r"row 2 \(line 3\), column completion_s: 41.5 s, but the trial is marked"
    ):
        import_trials(path, CONFIG)
    fine = table(tmp_path, "explore,1-0,0,4.0,true", "explore,1-0,1,,false", header=HEADER + ",completed")
    assert import_trials(fine, CONFIG)["completed"].tolist() == [True, False]


@pytest.mark.parametrize("suffix", [".txt", ".xlsx", ""])
def test_a_table_of_another_suffix_is_refused_as_the_docs_say(tmp_path: Path, suffix: str) -> None:
    path = table(tmp_path, "explore,1-0,0,4.0", name=f"rig{suffix}")
    with pytest.raises(DataError, match=r"unknown table format .*; use .csv, .tsv or .parquet"):
        read_table(path)


def test_a_utf16_or_binary_table_says_so(tmp_path: Path) -> None:
    path = tmp_path / "rig.csv"
    path.write_bytes(f"{HEADER}\nexplore,1-0,0,4.0\n".encode("utf-16"))
    with pytest.raises(DataError, match=r"rig.csv: not UTF-8 text .* such as UTF-16"):
        import_trials(path, CONFIG)
    (tmp_path / "rig.parquet").write_bytes(b"PAR1 not really")
    with pytest.raises(DataError, match=r"rig.parquet: cannot read the trial table"):
        import_trials(tmp_path / "rig.parquet", CONFIG)


def test_parquet_nulls_are_blank_cells(tmp_path: Path) -> None:
    frame = pd.DataFrame(
        {"task": ["explore", None], "team": ["1-0", "0-1"], "trial": [0, 0], "completion_s": [4.0, None]}
    )
    frame.to_parquet(tmp_path / "rig.parquet")
    with pytest.raises(DataError, match=r"rig.parquet: row 2, column task: unknown task ''"):
        import_trials(tmp_path / "rig.parquet", CONFIG)
    frame.loc[1, "task"] = "explore"
    frame["team"] = ["1-0", None]
    frame.to_parquet(tmp_path / "rig.parquet")
    with pytest.raises(DataError, match=r"rig.parquet: row 2, column team: "):
        import_trials(tmp_path / "rig.parquet", CONFIG)


def test_the_command_prints_one_line_for_keep_task(tmp_path: Path) -> None:
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(raw_config(data_dir=str(tmp_path / "data"))))
    path = table(tmp_path, "explore,1-0,0,4.0")
    run = CliRunner().invoke(app, ["import-trials", str(path), str(config), "--keep", "task"])
    assert run.exit_code == 2 and run.output.startswith("error: extra column(s) ['task']"), run.output
    assert not (tmp_path / "data").exists()
