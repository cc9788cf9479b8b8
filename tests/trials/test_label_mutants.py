"""Known answers the mutation run found missing in the label stage's Table III and sequential replay."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest

from capreq.config import example_config
from capreq.errors import ConfigError, DataError
from capreq.model import CapabilityModel
from capreq.trials import _labels as labels_module
from capreq.trials import label_trials, replay_sequential
from capreq.trials._labels import label_table, normalise_trials


def look_trials(times: list[float]) -> pd.DataFrame:
    """Trials of team 1-0 at "look" (threshold 3.5 s) only; "fetch" has none."""
    return pd.DataFrame({"task": "look", "team_id": "1-0", "trial": range(len(times)), "completion_s": times})


def look_model() -> CapabilityModel:
    """Accepts every team at "look" (any perception), needs a lifter at "fetch"."""
    return CapabilityModel(
        ("scout", "lifter"),
        ("P", "ML"),
        ("look", "fetch"),
        np.array([[1.0, 1.0], [0.0, 1.0]]),
        np.array([[1.0, 0.0], [0.0, 1.0]]),
    )


def test_a_task_without_trials_has_nan_times_and_no_errors() -> None:
    config = example_config()
    trials = look_trials([1.0, 2.0])
    table = label_table(trials, label_trials(trials, config), config, look_model())
    assert table["task"].tolist() == ["look", "fetch"]
    assert table.columns.tolist() == [
        *["task", "n_teams", "n_trials", "n_completed", "n_failed", "min_s", "max_s", "mean_s"],
        *["threshold_s", "n_valid", "n_errors", "error"],
    ]
    fetch = table.iloc[1]
    assert (fetch["n_teams"], fetch["n_trials"], fetch["n_completed"], fetch["n_valid"]) == (0, 0, 0, 0)
    assert math.isnan(fetch["min_s"]) and math.isnan(fetch["max_s"]) and math.isnan(fetch["mean_s"])
    assert fetch["n_errors"] == 0 and math.isnan(fetch["error"])  # no labelled team to be wrong on
    look = table.iloc[0]
    assert (look["n_errors"], look["error"]) == (0, 0.0)


def test_a_labels_table_without_valid_is_refused_by_name() -> None:
    config = example_config()
    trials = look_trials([1.0, 2.0])
    labels = label_trials(trials, config).drop(columns="valid")
    with pytest.raises(DataError, match=r"labels table: missing column\(s\) \['valid'\]"):
        label_table(trials, labels, config)


def test_a_trial_at_the_threshold_succeeds_in_the_replay() -> None:
    config = example_config()  # curtail, 2 trials at 0.8: both must succeed
    at_threshold = look_trials([3.5, 1.0])
    assert replay_sequential(at_threshold, config)["trial"].tolist() == [0, 1]
    just_over = look_trials([np.nextafter(3.5, 4.0), 1.0])
    assert replay_sequential(just_over, config)["trial"].tolist() == [0]


def interleaved_trials(teams: int) -> pd.DataFrame:
    """One trial per team and task, the tasks alternating row by row, "fetch" failing with "stuck"."""
    rows = [
        {"task": task, "team_id": f"{i}-1", "trial": 0, "completion_s": 1.0 if task == "look" else np.nan}
        for i in range(teams)
        for task in ("fetch", "look")
    ]
    table = pd.DataFrame(rows)
    table["failure"] = np.where(table["task"] == "fetch", "stuck", "")
    return table


def test_labels_keep_config_task_order_and_first_seen_team_order() -> None:
    config = example_config(sim={"trials": 1})  # "look" before "fetch", not alphabetical
    labels = label_trials(interleaved_trials(40), config)  # enough rows for an unstable sort to show
    assert labels["task"].tolist() == ["look"] * 40 + ["fetch"] * 40
    assert labels["team_id"].tolist() == [f"{i}-1" for i in range(40)] * 2
    assert labels.index.tolist() == list(range(80))


def test_label_columns_and_their_types() -> None:
    config = example_config(sim={"trials": 1})
    labels = label_trials(interleaved_trials(2), config)
    assert labels.columns.tolist() == [
        *["task", "team_id", "scout", "lifter", "n_trials", "n_success", "success_share"],
        *["lower_bound", "valid", "decided", "n_completed", "n_failed", "failures", "threshold_s"],
        *["required_successes", "rule"],
    ]
    for column in ("n_trials", "n_success", "n_completed", "n_failed", "required_successes"):
        assert labels[column].dtype == np.int64, column
    assert labels["rule"].tolist() == ["k_of_n"] * 4
    assert labels["n_failed"].tolist() == [0, 0, 1, 1]
    assert labels["n_success"].tolist() == [1, 1, 0, 0]


def test_distinct_failures_are_joined_once_each_in_order() -> None:
    trials = look_trials([np.nan, np.nan, np.nan]).assign(failure=["stuck", "crash", "stuck"])
    config = example_config(sim={"trials": 3}, labeling={"sequential": "none"})
    assert label_trials(trials, config)["failures"].tolist() == ["stuck; crash"]


def test_the_unreachable_rule_warning_names_rule_level_and_the_caller() -> None:
    config = example_config(labeling={"rule": "wilson", "confidence": 0.9, "min_probability": 0.8})
    with pytest.warns(UserWarning) as caught:
        label_trials(look_trials([1.0, 2.0]), config)
    assert str(caught[0].message) == (
        "labeling: with 2 trials per team the wilson rule at confidence 0.9 can never reach "
        "P >= 0.8; every such team is labelled invalid (run more trials or use k_of_n)"
    )
    assert caught[0].filename != labels_module.__file__  # it points past the library, at a caller


def test_no_warning_when_every_trial_must_succeed() -> None:
    config = example_config()  # k_of_n, 2 trials at 0.8: 2 of 2 is reachable
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        labels = label_trials(look_trials([1.0, 2.0]), config)
    assert labels["required_successes"].tolist() == [2] and labels["valid"].tolist() == [True]


def test_normalised_trials_add_only_their_columns() -> None:
    trials = look_trials([1.0, 2.0])
    trials.index = [10, 11]  # a dropped index must not come back as a column
    table = normalise_trials(trials, example_config())
    assert table.columns.tolist() == [
        *["task", "team_id", "trial", "completion_s", "scout", "lifter", "completed", "failure"]
    ]
    assert table.index.tolist() == [0, 1]
    categorical = normalise_trials(trials.astype({"task": "category"}), example_config())
    assert not isinstance(categorical["task"].dtype, pd.CategoricalDtype)  # task names, as text


@pytest.mark.parametrize(
    ("columns", "match"),
    [
        (
            ["task", "trial", "completion_s"],
            r'^trials table: missing column\(s\) \["team_id \(or count '
            r"columns \['scout', 'lifter'\]\)\"\]$",
        ),
        (["task", "team_id", "trial"], r"^trials table: missing column\(s\) \['completion_s'\]$"),
    ],
)
def test_a_missing_column_is_named_in_the_default_source(columns: list[str], match: str) -> None:
    with pytest.raises(DataError, match=match):
        normalise_trials(look_trials([1.0])[columns], example_config())


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"team_id": ["1-x", "1-0"]}, r"^my\.csv: column team_id: "),
        ({"completion_s": [-1.0, 2.0]}, r"^my\.csv: row 0, column completion_s: negative time -1\.0$"),
        ({"trial": [0, 0]}, r"^my\.csv: row 1: trial 0 of team 1-0 at task 'look' appears twice$"),
    ],
)
def test_each_refusal_names_the_source(change: dict, match: str) -> None:
    trials = look_trials([1.0, 2.0]).assign(**change)
    with pytest.raises(DataError, match=match):
        normalise_trials(trials, example_config(), source="my.csv")


def test_negative_integer_counts_are_refused() -> None:
    trials = look_trials([1.0]).drop(columns="team_id").assign(scout=[-1], lifter=[0])
    with pytest.raises(DataError, match=r"row 0, column scout: .* non-negative integers, got -1"):
        normalise_trials(trials, example_config())


def test_optional_columns_are_filled_and_read() -> None:
    config = example_config()
    trials = look_trials([1.0, 2.0, 3.0]).assign(completion_s=["1.5", "", "late"])
    table = normalise_trials(trials, config)
    assert table["completion_s"].tolist()[0] == 1.5 and table["completion_s"].isna().tolist() == [
        False,
        True,
        True,
    ]
    assert table["completed"].tolist() == [True, False, False]
    assert table["failure"].tolist() == ["", "", ""]
    given = look_trials([1.0, 2.0, 3.0]).assign(completed=[False, None, True], failure=["x", None, ""])
    table = normalise_trials(given, config)
    assert table["completed"].tolist() == [False, False, True]  # the given column, NaN as not completed
    assert table["failure"].tolist() == ["x", "", ""]
    nullable = pd.array([False, None, True], dtype="boolean")  # as a Parquet column with a gap reads
    table = normalise_trials(look_trials([1.0, 2.0, 3.0]).assign(completed=nullable), config)
    assert table["completed"].tolist() == [False, False, True]


def test_the_first_bad_count_is_named_past_zero_counts() -> None:
    trials = look_trials([1.0, 2.0]).drop(columns="team_id").assign(scout=[0.0, 1.5], lifter=[1.0, 0.0])
    with pytest.raises(DataError, match=r"row 1, column scout: .* non-negative integers, got 1\.5$"):
        normalise_trials(trials, example_config())


@pytest.mark.parametrize("value", [float("nan"), float("inf"), "3.5", None])
def test_a_threshold_that_is_no_finite_number_is_missing(value: object) -> None:
    config = example_config()
    config.tasks[0].threshold_s = value  # type: ignore[assignment]  # past validation, as a config built in code can be
    message = (
        r"^tasks\[0\] \(look\)\.threshold_s: missing; every task needs a positive completion-time "
        r"threshold in seconds$"
    )
    with pytest.raises(ConfigError, match=message):
        label_trials(look_trials([1.0]), config)


def test_team_ids_are_made_from_count_columns() -> None:
    trials = look_trials([1.0, 2.0]).drop(columns="team_id").assign(scout=[1, 2], lifter=[0, 1])
    table = normalise_trials(trials, example_config())
    assert table["team_id"].tolist() == ["1-0", "2-1"]
    assert "TEAM_ID" not in table.columns and "XXteam_idXX" not in table.columns


def test_a_completed_trial_without_a_time_is_refused_at_its_row() -> None:
    trials = look_trials([1.0, np.nan]).assign(completed=[True, True])
    match = (
        r"^trials table: row 1, column completion_s: completed trial without a finite "
        r"completion time \(nan\)$"
    )
    with pytest.raises(DataError, match=match):
        normalise_trials(trials, example_config())
