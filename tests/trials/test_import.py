"""Importing real trial tables: CSV/Parquet, both team layouts, named errors, and labels downstream."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from capreq.cli import app
from capreq.config import ExperimentConfig, parse_config
from capreq.errors import DataError
from capreq.model import CapabilityModel
from capreq.trials._import import append_trials, import_trials, read_table
from capreq.trials._labels import label_trials

TYPES = ["scout", "carrier", "lifter"]


def config_dict() -> dict:
    """Three agent types; pick admits only carrier/lifter and needs a lifter."""
    return {
        "experiment": "imported",
        "agent_types": [
            {"name": "scout", "speed_mps": 1.0, "perception_range_m": 1.5},
            {"name": "carrier", "speed_mps": 0.5, "perception_range_m": 1.0, "manipulation": "light"},
            {"name": "lifter", "speed_mps": 0.5, "perception_range_m": 1.0, "manipulation": "heavy"},
        ],
        "tasks": [
            {"name": "explore", "kind": "explore", "threshold_s": 100.0},
            {
                "name": "pick",
                "kind": "pick_mixed",
                "threshold_s": 50.0,
                "allowed_types": ["carrier", "lifter"],
                "required_any": [["lifter"]],
            },
        ],
        "sampling": {"max_per_type": 3, "max_team_size": 4},
        "learning": {
            "capabilities": ["P", "M"],
            "capability_mask": {"P": TYPES, "M": ["carrier", "lifter"]},
            "requirement_mask": {"explore": ["P"], "pick": ["M"]},
        },
    }


@pytest.fixture()
def config(tmp_path: Path) -> ExperimentConfig:
    """The test config, writing artifacts under tmp_path."""
    return parse_config({**config_dict(), "data_dir": str(tmp_path / "data")})


CSV_COUNTS = """task,scout,carrier,lifter,trial,completion_s
explore,2,0,0,0,50.5
explore,2,0,0,1,
pick,0,1,1,0,30
pick,0,1,1,1,45.25
"""

CSV_TEAM = """task,team,trial,completion_s,completed,failure
explore,2-0-0,0,50.5,true,
explore,2-0-0,1,,false,battery died
pick,0-1-1,0,30,yes,
pick,0-1-1,1,45.25,1,
"""


def write(tmp_path: Path, text: str, name: str = "trials.csv") -> Path:
    """Write a CSV fixture."""
    path = tmp_path / name
    path.write_text(text)
    return path


def test_count_columns_and_team_column_give_the_same_table(tmp_path: Path, config: ExperimentConfig) -> None:
    by_counts = import_trials(write(tmp_path, CSV_COUNTS, "a.csv"), config)
    by_team = import_trials(write(tmp_path, CSV_TEAM, "b.csv"), config)
    assert list(by_counts.columns) == [
        "task",
        "team_id",
        *TYPES,
        "trial",
        "seed",
        "completion_s",
        "completed",
        "failure",
        "trace",
    ]
    assert list(by_counts["team_id"]) == ["2-0-0", "2-0-0", "0-1-1", "0-1-1"]
    assert list(by_counts["completed"]) == [True, False, True, True]
    np.testing.assert_array_equal(by_counts["completion_s"], [50.5, np.nan, 30.0, 45.25])
    assert (by_counts["seed"] == -1).all() and (by_counts["trace"] == "").all()
    assert list(by_team["failure"]) == ["", "battery died", "", ""]
    pd.testing.assert_frame_equal(by_counts.drop(columns="failure"), by_team.drop(columns="failure"))


def test_parquet_and_labels_downstream(tmp_path: Path, config: ExperimentConfig) -> None:
    frame = pd.DataFrame(
        {
            "task": ["pick"] * 5,
            "scout": 0,
            "carrier": 2,
            "lifter": 1,
            "trial": range(5),
            "completion_s": [10.0, 20.0, 30.0, 40.0, 70.0],
        }
    )
    path = tmp_path / "real.parquet"
    frame.to_parquet(path)
    trials = import_trials(path, config)
    labels = label_trials(trials, config)
    assert labels[["team_id", "n_trials", "n_success"]].values.tolist() == [["0-2-1", 5, 4]]
    assert bool(labels.loc[0, "valid"])  # 4 of 5 within 50 s


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("task,scout,carrier,lifter,trial\nexplore,1,0,0,0\n", r"missing column\(s\) \['completion_s'\]"),
        (
            "task,scout,carrier,trial,completion_s\nexplore,1,0,0,3\n",
            r"missing column\(s\).*count column\(s\) \['lifter'\]",
        ),
        (
            "task,scout,carrier,lifter,drone,trial,completion_s\nexplore,1,0,0,0,0,3\n",
            r"column\(s\) \['drone'\]: unknown agent type",
        ),
        (
            "task,team,trial,completion_s\nexplore,1-0-0,0,3\nexplore,1-0-0,1,-2\n",
            r"trials\.csv: row 2 \(line 3\), column completion_s: negative time -2\.0",
        ),
        (
            "task,team,trial,completion_s\nexplore,1-0-0,0,3\nfly,1-0-0,1,2\n",
            r"row 2 \(line 3\), column task: unknown task 'fly'",
        ),
        (
            "task,team,trial,completion_s\npick,1-0-1,0,3\n",
            r"row 1 \(line 2\): team 1-0-1 .*not allowed at task 'pick': agent type\(s\) \['scout'\]",
        ),
        ("task,team,trial,completion_s\npick,0-2-0,0,3\n", r"needs at least one of \['lifter'\]"),
        ("task,team,trial,completion_s\nexplore,4-0-0,0,3\n", r"more than sampling\.max_per_type = 3"),
        ("task,team,trial,completion_s\nexplore,2-2-1,0,3\n", r"5 agents exceed sampling\.max_team_size"),
        ("task,team,trial,completion_s\nexplore,1-0,0,3\n", r"row 1 \(line 2\), column team: team '1-0'"),
        ("task,team,trial,completion_s\nexplore,1-0-0,x,3\n", r"column trial: expected a non-negative int"),
        ("task,team,trial,completion_s\nexplore,1-0-0,0,fast\n", r"column completion_s: not a number"),
        ("task,team,trial,completion_s,completed\nexplore,1-0-0,0,,true\n", r"marked completed but has no"),
        ("task,team,trial,completion_s,completed\nexplore,1-0-0,0,3,maybe\n", r"expected true/false"),
        ("task,team,trial,completion_s\nexplore,1-0-0,0,3\nexplore,1-0-0,0,4\n", r"row 2.*appears twice"),
        (
            "task,scout,carrier,lifter,team,trial,completion_s\nexplore,1,0,0,2-0-0,0,3\n",
            r"column team: '2-0-0' disagrees with the count columns \(1-0-0\)",
        ),
        ("task,team,trial,completion_s\n", r"no rows"),
    ],
)
def test_named_errors(tmp_path: Path, config: ExperimentConfig, text: str, message: str) -> None:
    with pytest.raises(DataError, match=message):
        import_trials(write(tmp_path, text), config)


def test_file_errors_and_extra_columns(tmp_path: Path, config: ExperimentConfig) -> None:
    with pytest.raises(DataError, match="not found"):
        import_trials(tmp_path / "nope.csv", config)
    with pytest.raises(DataError, match="unknown table format"):
        import_trials(write(tmp_path, CSV_TEAM, "trials.xlsx"), config)
    text = CSV_TEAM.replace("failure\n", "failure,operator\n").replace("\n", ",ann\n")
    text = text.replace("failure,operator,ann\n", "failure,operator\n")
    path = write(tmp_path, text)
    with pytest.raises(DataError, match=r"\['operator'\]: unknown agent type"):
        import_trials(path, config)
    table = import_trials(path, config, extra_columns=["operator"])
    assert list(table["operator"]) == ["ann"] * 4


def test_import_command_writes_the_trials_artifact(tmp_path: Path, config: ExperimentConfig) -> None:

    config_path = tmp_path / "config.yaml"
    config_path.write_text(yaml.safe_dump({**config_dict(), "data_dir": str(tmp_path / "data")}))
    runner = CliRunner()
    source = write(tmp_path, CSV_TEAM)
    result = runner.invoke(app, ["import-trials", str(source), str(config_path)])
    assert result.exit_code == 0, result.output
    target = tmp_path / "data" / "imported" / "trials.parquet"
    pd.testing.assert_frame_equal(pd.read_parquet(target), import_trials(source, config))
    again = runner.invoke(app, ["import-trials", str(source), str(config_path)])
    assert again.exit_code == 2 and "already exists" in again.output
    bad = write(tmp_path, CSV_TEAM.replace("pick,0-1-1,0", "fly,0-1-1,0"), "bad.csv")
    failed = runner.invoke(app, ["import-trials", str(bad), str(config_path), "--force"])
    assert failed.exit_code == 2 and "unknown task 'fly'" in failed.output


def test_import_command_learn_writes_model(tmp_path: Path) -> None:

    config_path = tmp_path / "config.yaml"
    config_path.write_text(yaml.safe_dump({**config_dict(), "data_dir": str(tmp_path / "data")}))
    rows = ["task,team,trial,completion_s"]
    for team, time_s, task in (
        ("2-0-0", 40, "explore"),
        ("1-0-0", 400, "explore"),
        ("0-1-1", 30, "pick"),
        ("0-0-1", 90, "pick"),
    ):
        rows += [f"{task},{team},{trial},{time_s + trial}" for trial in range(5)]
    source = write(tmp_path, "\n".join(rows) + "\n")
    result = CliRunner().invoke(app, ["import-trials", str(source), str(config_path), "--learn"])
    assert result.exit_code == 0, result.output
    assert "2 of 4 teams valid" in result.output and "A (capability x agent type)" in result.output
    exp_dir = tmp_path / "data" / "imported"
    model = CapabilityModel.from_json(exp_dir / "model.json")
    assert model.predict(np.array([[2, 0, 0], [1, 0, 0]]), ["explore", "explore"]).tolist() == [True, False]
    assert model.predict(np.array([[0, 1, 1], [0, 0, 1]]), ["pick", "pick"]).tolist() == [True, False]
    report = json.loads((exp_dir / "learn_report.json").read_text())
    assert [row["error"] for row in report["tasks"]] == [0.0, 0.0]
    table = pd.read_parquet(exp_dir / "label_table.parquet")
    assert table["n_valid"].tolist() == [1, 1] and table["error"].tolist() == [0.0, 0.0]
    assert pd.read_parquet(exp_dir / "labels.parquet")["valid"].tolist() == [True, False, True, False]


def test_seeds_are_kept_exactly(tmp_path: Path, config: ExperimentConfig) -> None:
    text = CSV_TEAM.replace("failure\n", "failure,seed\n").replace(",\n", ",,6185393604102250761\n")
    text = text.replace("battery died\n", "battery died,-3\n")
    table = import_trials(write(tmp_path, text), config)
    assert table["seed"].tolist() == [6185393604102250761, -3, 6185393604102250761, 6185393604102250761]
    frame = pd.DataFrame(
        {
            "task": ["explore"],
            "team": ["1-0-0"],
            "trial": [np.int64(2)],
            "completion_s": [1.5],
            "seed": [np.int64(2**62 + 1)],
        }
    )
    frame.to_parquet(tmp_path / "t.parquet")
    assert import_trials(tmp_path / "t.parquet", config)["seed"].tolist() == [2**62 + 1]


# Known answers the mutation run found missing.

HEADER = "task,team,trial,completion_s"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            HEADER + ",completed\nexplore,1-0-0,0,,true\n",
            r"trials\.csv: row 1 \(line 2\), column completion_s: the trial is marked completed but has no "
            r"completion time$",
        ),
        (
            HEADER + ",completed\nexplore,1-0-0,0,3,maybe\n",
            r"trials\.csv: row 1 \(line 2\), column completed: expected true/false, got 'maybe'$",
        ),
        (
            HEADER + "\nexplore,1-0-0,0,3\nexplore,1-0-0,0,4\n",
            r"trials\.csv: row 2 \(line 3\), column trial: trial 0 of team 1-0-0 at task 'explore' "
            r"appears twice$",
        ),
        (
            HEADER + "\npick,1-0-1,0,3\n",
            r"trials\.csv: row 1 \(line 2\): team 1-0-1 \{'scout': 1, 'lifter': 1\} is not allowed at task "
            r"'pick': agent type\(s\) \['scout'\] not in its allowed_types \['carrier', 'lifter'\]$",
        ),
        (HEADER + "\nexplore,0-0-0,0,3\n", r"is not allowed at task 'explore': the team is empty$"),
        (HEADER + "\npick,0-4-1,0,3\n", r"more than sampling\.max_per_type = 3 of \['carrier'\]$"),
        (HEADER + "\nexplore,3-1-1,0,3\n", r": 5 agents exceed sampling\.max_team_size = 4$"),
        (
            "task,trial\nexplore,0\nexplore,0,extra\n",
            r"trials\.csv: cannot read the trial table: Error tokenizing data\. C error: Expected 2 fields "
            r"in line 3, saw 3$",
        ),
    ],
)
def test_each_refusal_says_where_and_why_in_full(
    tmp_path: Path, config: ExperimentConfig, text: str, message: str
) -> None:
    with pytest.raises(DataError, match=message):
        import_trials(write(tmp_path, text), config)


def test_blank_words_short_times_and_team_columns_beside_counts(
    tmp_path: Path, config: ExperimentConfig
) -> None:
    text = (
        "task,scout,carrier,lifter,team,trial,completion_s\n"
        'explore,1,0,0,,0,nan\nexplore,1,0,0,"1,0,0",1,NaN\nexplore,1,0,0,1-0-0,2,NA\n'
        "explore,1,0,0,,3,0\nexplore,1,0,0,,4,0.5\n"
    )
    trials = import_trials(write(tmp_path, text), config)
    assert trials["completed"].tolist() == [False, False, False, True, True]
    assert trials["completion_s"].tolist()[3:] == [0.0, 0.5]


def test_parquet_outcomes_as_bools_or_numbers_with_a_stored_index(
    tmp_path: Path, config: ExperimentConfig
) -> None:
    frame = pd.DataFrame(
        {
            "task": "explore",
            "team": "1-0-0",
            "trial": [0, 1, 2, 3],
            "completion_s": [1.0, np.nan, 2.0, np.nan],
        },
        index=[10, 11, 12, 13],  # kept by Parquet, so the rows' labels are not 0..n-1
    )
    for completed in ([True, False, True, False], [1.0, 0.0, 1.0, 0.0], [1, 0, 1, 0]):
        frame.assign(completed=completed).to_parquet(tmp_path / "rig.parquet")
        trials = import_trials(tmp_path / "rig.parquet", config)
        assert trials["completed"].tolist() == [True, False, True, False]
        assert trials["completion_s"].tolist()[::2] == [1.0, 2.0]
    frame.assign(completed=[2.0, 0.0, 1.0, 0.0]).to_parquet(tmp_path / "rig.parquet")
    with pytest.raises(DataError, match=r"row 1, column completed: expected true/false, got 2\.0$"):
        import_trials(tmp_path / "rig.parquet", config)


def test_appended_trials_follow_the_old_ones_and_a_repeat_is_named() -> None:
    old = pd.DataFrame({"task": ["look", "look"], "team_id": ["1-0", "2-0"], "trial": [0, 0], "x": [1, 2]})
    new = pd.DataFrame({"task": ["look", "look"], "team_id": ["1-0", "1-0"], "trial": [1, 2], "x": [3, 4]})
    both = append_trials(old, new, "more.csv")
    assert both["x"].tolist() == [1, 2, 3, 4] and both.index.tolist() == [0, 1, 2, 3]
    again = new.assign(trial=[3, 0], team_id=["1-0", "2-0"])
    message = r"^more\.csv: row 2 \(line 3\): trial 0 of team 2-0 at task 'look' was imported before$"
    with pytest.raises(DataError, match=message):
        append_trials(old, again, "more.csv")
    other_task = new.assign(task="fetch", trial=0)  # the same team and trial at another task is new
    assert len(append_trials(old, other_task, "more.csv")) == 4


def test_whole_numbers_from_parquet_floats_and_seeds_at_the_int64_edges(
    tmp_path: Path, config: ExperimentConfig
) -> None:
    edge = 2**63 - 1
    text = f"{HEADER},seed\nexplore,1-0-0,0,3,{edge}\nexplore,1-0-0,1,3,-{edge}\n"
    assert import_trials(write(tmp_path, text), config)["seed"].tolist() == [edge, -edge]
    with pytest.raises(DataError, match=r"row 1 \(line 2\), column seed: expected an integer, got 'x'$"):
        import_trials(write(tmp_path, f"{HEADER},seed\nexplore,1-0-0,0,3,x\n"), config)
    frame = pd.DataFrame(
        {"task": "explore", "team": "1-0-0", "trial": [0.0, 1.0], "completion_s": [1.0, 2.0]}
    )
    frame.to_parquet(tmp_path / "rig.parquet")
    assert import_trials(tmp_path / "rig.parquet", config)["trial"].tolist() == [0, 1]
    for bad in (1.5, np.nan):
        frame.assign(trial=[0.0, bad]).to_parquet(tmp_path / "rig.parquet")
        with pytest.raises(DataError, match=r"row 2, column trial: expected a non-negative integer, got "):
            import_trials(tmp_path / "rig.parquet", config)


def test_a_time_beside_not_completed_is_refused_in_full(tmp_path: Path, config: ExperimentConfig) -> None:
    message = (
        r"trials\.csv: row 1 \(line 2\), column completion_s: 3 s, but the trial is marked not completed; "
        r"leave completion_s empty for a trial that did not finish \(put the reason in failure\), or mark "
        r"it completed$"
    )
    with pytest.raises(DataError, match=message):
        import_trials(write(tmp_path, f"{HEADER},completed\nexplore,1-0-0,0,3,false\n"), config)


def test_each_table_format_by_its_suffix(tmp_path: Path) -> None:
    (tmp_path / "t.tsv").write_text("task\ttrial\tcompletion_s\nexplore\t0\t\n")
    assert read_table(tmp_path / "t.tsv").to_dict("list") == {
        "task": ["explore"],
        "trial": ["0"],
        "completion_s": [""],
    }
    pd.DataFrame({"task": ["explore"], "trial": [0]}).to_parquet(tmp_path / "t.pq")
    assert read_table(tmp_path / "t.pq").to_dict("list") == {"task": ["explore"], "trial": [0]}
    (tmp_path / "trials").write_text("task\n")
    with pytest.raises(
        DataError, match=r"unknown table format 'without a suffix'; use \.csv, \.tsv or \.parquet$"
    ):
        read_table(tmp_path / "trials")
    (tmp_path / "folder.csv").mkdir()
    with pytest.raises(DataError, match=r"folder\.csv: is a folder, not a trial table$"):
        read_table(tmp_path / "folder.csv")


def test_a_partial_set_of_count_columns_must_agree_with_the_team(
    tmp_path: Path, config: ExperimentConfig
) -> None:
    text = "task,team,scout,trial,completion_s\nexplore,1-0-0,1,0,3\nexplore,1-0-0,1,1,3\n"
    assert import_trials(write(tmp_path, text), config)["team_id"].tolist() == ["1-0-0", "1-0-0"]
    text = "task,team,scout,trial,completion_s\nexplore,1-0-0,1,0,3\nexplore,1-0-0,2,1,3\n"
    with pytest.raises(
        DataError, match=r"trials\.csv: row 2 \(line 3\), column scout: 2 disagrees with team '1-0-0'$"
    ):
        import_trials(write(tmp_path, text), config)
    with pytest.raises(
        DataError, match=r"row 1 \(line 2\), column team: .* \(order \['scout', 'carrier', 'lifter'\]\)$"
    ):
        import_trials(write(tmp_path, f"{HEADER}\nexplore,1-x-0,0,3\n"), config)


@pytest.mark.parametrize("cell", ["2.5", "inf"])
def test_a_trial_number_in_text_must_be_whole(tmp_path: Path, config: ExperimentConfig, cell: str) -> None:
    with pytest.raises(DataError, match=rf"column trial: expected a non-negative integer, got '{cell}'$"):
        import_trials(write(tmp_path, f"{HEADER}\nexplore,1-0-0,{cell},3\n"), config)
    assert import_trials(write(tmp_path, f"{HEADER}\nexplore,1-0-0,3.0,3\n"), config)["trial"].tolist() == [3]


def test_a_team_outside_a_later_task_is_found_when_an_earlier_task_has_no_rows(
    tmp_path: Path, config: ExperimentConfig
) -> None:
    with pytest.raises(DataError, match=r"not allowed at task 'pick'"):
        import_trials(write(tmp_path, f"{HEADER}\npick,0-2-0,0,3\n"), config)


def test_a_list_in_a_parquet_cell_is_read_as_its_text(tmp_path: Path, config: ExperimentConfig) -> None:
    frame = pd.DataFrame({"task": ["explore"], "team": ["1-0-0"], "trial": [0], "completion_s": [np.nan]})
    frame.assign(failure=[["stuck"]]).to_parquet(tmp_path / "rig.parquet")
    assert import_trials(tmp_path / "rig.parquet", config)["failure"].tolist() == ["['stuck']"]


def test_text_cells_are_kept_as_written(tmp_path: Path, config: ExperimentConfig) -> None:
    for name, sep in (("t.csv", ", "), ("t.tsv", "\t")):
        (tmp_path / name).write_text(
            sep.join(["task", "trial", "failure"]) + "\n" + sep.join(["NA", "0", ""]) + "\n"
        )
        assert read_table(tmp_path / name).to_dict("list") == {
            "task": ["NA"],
            "trial": ["0"],
            "failure": [""],
        }
    text = f"{HEADER},failure,trace\nexplore,1-0-0,0,, stuck ,traces/0.mcap\nexplore,1-0-0,1,3,,\n"
    trials = import_trials(write(tmp_path, text), config)
    assert trials["failure"].tolist() == ["stuck", ""] and trials["trace"].tolist() == ["traces/0.mcap", ""]
    bare = import_trials(write(tmp_path, f"{HEADER}\nexplore,1-0-0,0,3\n"), config)
    assert bare["failure"].tolist() == [""] and bare["trace"].tolist() == [""]


def test_an_extra_column_the_table_has_is_refused_in_full(tmp_path: Path, config: ExperimentConfig) -> None:
    message = (
        r"^extra column\(s\) \['trial'\]: the trials table has them already \(its columns are read, not "
        r"carried through\); keep only other columns$"
    )
    with pytest.raises(DataError, match=message):
        import_trials(write(tmp_path, f"{HEADER}\nexplore,1-0-0,0,3\n"), config, extra_columns=["trial"])


def test_a_team_outside_a_later_task_is_found_after_an_earlier_task_passes(
    tmp_path: Path, config: ExperimentConfig
) -> None:
    with pytest.raises(DataError, match=r"row 2 \(line 3\): team 0-2-0 .* not allowed at task 'pick'"):
        import_trials(write(tmp_path, f"{HEADER}\nexplore,1-0-0,0,3\npick,0-2-0,0,3\n"), config)


def test_a_bad_partial_count_beside_the_team_is_named(tmp_path: Path, config: ExperimentConfig) -> None:
    text = "task,team,scout,trial,completion_s\nexplore,1-0-0,x,0,3\n"
    with pytest.raises(
        DataError, match=r"trials\.csv: row 1 \(line 2\), column scout: expected a non-negative"
    ):
        import_trials(write(tmp_path, text), config)
