"""Probabilistic validity labels: a team is valid for a task when P(completion <= threshold) is high enough.

Each (task, team) has n trials, of which n_success finished within the task's threshold (a trial that
did not complete, crashed or failed counts as unsuccessful). The rule comes from ``config.labeling``:

- ``k_of_n``: valid iff n_success >= ceil(min_probability * n), the paper's "at least 4 of 5";
- ``wilson`` / ``clopper_pearson``: valid iff the one-sided lower confidence bound on the success
  probability, at ``confidence``, is >= min_probability.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd

from capreq.config import ExperimentConfig
from capreq.errors import ConfigError, DataError
from capreq.model import CapabilityModel
from capreq.space import parse_team, team_id
from capreq.trials._rules import EPS, required_successes, success_lower_bound
from capreq.trials._sequential import StoppingRule, sequential_decision, team_decisions

REQUIRED_TRIAL_COLUMNS = ("task", "trial", "completion_s")


def label_trials(trials: pd.DataFrame, config: ExperimentConfig) -> pd.DataFrame:
    """The label stage: one validity label per (task, team) from its trials and ``config.labeling``.

    A trial succeeds when it completed within its task's threshold_s; a team is valid when the
    rule's `success_lower_bound` of its successes reaches ``labeling.min_probability``.

    Parameters
    ----------
    trials : DataFrame
        The trials table (simulated or imported): task, trial, completion_s and the team (team_id
        or one count column per agent type); optional completed and failure.
    config : ExperimentConfig
        The agent types, the tasks' thresholds and the labeling rule.

    Returns
    -------
    DataFrame
        One row per (task, team), tasks in config order: task, team_id, the count columns,
        n_trials, n_success, success_share, lower_bound, valid, decided (the rule settled the label:
        see `StoppingRule`), n_completed, n_failed, failures
        (the distinct reasons), threshold_s, required_successes, rule.

    Raises
    ------
    DataError
        When the trials table is malformed (see `normalise_trials`).
    ConfigError
        When a task has no positive threshold or the rule is unknown.

    Warns
    -----
    UserWarning
        When the number of trials is too small for the rule ever to label a team valid.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> import numpy as np
    >>> import pandas as pd
    >>> trials = pd.DataFrame(
    ...     {
    ...         "task": ["look"] * 10,
    ...         "team_id": ["1-0"] * 5 + ["2-0"] * 5,
    ...         "trial": list(range(5)) * 2,
    ...         "completion_s": [1.5, 2.0, 2.5, 3.0, 4.0, 1.0, 1.5, np.nan, np.nan, 2.0],
    ...     }
    ... )
    >>> labels = label_trials(trials, config)
    >>> labels[["team_id", "n_success", "required_successes", "valid"]].to_dict("list")
    {'team_id': ['1-0', '2-0'], 'n_success': [4, 3], 'required_successes': [4, 4], 'valid': [True, False]}
    """
    rule = config.labeling.rule
    p_min, confidence = config.labeling.min_probability, config.labeling.confidence
    table = normalise_trials(trials, config)
    thresholds = task_thresholds(config)
    table["success"] = (table["completed"] & (table["completion_s"] <= table["task"].map(thresholds))).astype(
        int
    )
    table["is_failed"] = (table["failure"] != "").astype(int)
    keys = ["task", "team_id", *config.agent_type_names]
    grouped = table.groupby(keys, sort=False)
    labels = grouped.agg(
        n_trials=("trial", "size"),
        n_success=("success", "sum"),
        n_completed=("completed", "sum"),
        n_failed=("is_failed", "sum"),
    ).reset_index()
    labels["failures"] = grouped["failure"].agg(_distinct_failures).to_numpy()
    labels["success_share"] = labels["n_success"] / labels["n_trials"]
    labels["lower_bound"] = success_lower_bound(
        labels["n_success"].to_numpy(), labels["n_trials"].to_numpy(), rule, confidence
    )
    labels["valid"], labels["decided"] = team_decisions(
        table, keys, StoppingRule.from_config(config), labels["lower_bound"].to_numpy() >= p_min - EPS
    )
    labels["threshold_s"] = labels["task"].map(thresholds)
    need = {n: required_successes(n, rule, p_min, confidence) for n in labels["n_trials"].unique()}
    labels["required_successes"] = labels["n_trials"].map(need).astype(int)
    labels["rule"] = rule
    _warn_unreachable(need, rule, p_min, confidence)
    order = {name: i for i, name in enumerate(config.task_names)}
    labels = labels.sort_values("task", key=lambda s: s.map(order), kind="stable")
    columns = [
        *keys,
        "n_trials",
        "n_success",
        "success_share",
        "lower_bound",
        "valid",
        "decided",
        "n_completed",
        "n_failed",
        "failures",
        "threshold_s",
        "required_successes",
        "rule",
    ]
    return labels[columns].reset_index(drop=True)


def task_thresholds(config: ExperimentConfig) -> dict[str, float]:
    """Each task's completion-time threshold, or a ConfigError naming a missing/non-positive one.

    Parameters
    ----------
    config : ExperimentConfig
        The tasks.

    Returns
    -------
    dict of str to float
        Task name -> threshold_s.

    Raises
    ------
    ConfigError
        When a task's threshold is missing, not finite or not positive.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> task_thresholds(config)
    {'look': 3.5, 'fetch': 15.0}
    """
    thresholds = {}
    for index, task in enumerate(config.tasks):
        value = getattr(task, "threshold_s", None)
        if value is None or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(
                f"tasks[{index}] ({task.name}).threshold_s: missing; every task needs "
                "a positive completion-time threshold in seconds"
            )
        if value <= 0:
            raise ConfigError(f"tasks[{index}] ({task.name}).threshold_s: must be > 0, got {value}")
        thresholds[task.name] = float(value)
    return thresholds


def normalise_trials(
    trials: pd.DataFrame, config: ExperimentConfig, source: str = "trials table"
) -> pd.DataFrame:
    """A checked copy of a trials table with team_id, count columns, completed and failure filled in.

    Parameters
    ----------
    trials : DataFrame
        Columns task, trial, completion_s and team_id or one count column per agent type (both:
        they must agree); optional completed (default: completion_s is finite) and failure.
    config : ExperimentConfig
        The agent types and tasks.
    source : str, default "trials table"
        Names the table in error messages.

    Returns
    -------
    DataFrame
        A copy with both team_id and the count columns (int64), completion_s (float), completed
        (bool) and failure (str, "" for none).

    Raises
    ------
    DataError
        Naming the row and column: a missing column, an unknown task, a bad team id or count,
        a negative completion time, a completed trial without one, or a (task, team, trial)
        seen twice.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> import numpy as np
    >>> import pandas as pd
    >>> trials = pd.DataFrame(
    ...     {
    ...         "task": ["look"] * 10,
    ...         "team_id": ["1-0"] * 5 + ["2-0"] * 5,
    ...         "trial": list(range(5)) * 2,
    ...         "completion_s": [1.5, 2.0, 2.5, 3.0, 4.0, 1.0, 1.5, np.nan, np.nan, 2.0],
    ...     }
    ... )
    >>> table = normalise_trials(trials, config)
    >>> table[["team_id", "scout", "lifter", "completed", "failure"]].to_dict("records")[7]
    {'team_id': '2-0', 'scout': 2, 'lifter': 0, 'completed': False, 'failure': ''}
    """
    missing = [c for c in REQUIRED_TRIAL_COLUMNS if c not in trials.columns]
    types = config.agent_type_names
    missing_counts = [c for c in types if c not in trials.columns]
    if missing_counts and "team_id" not in trials.columns:
        missing.append(f"team_id (or count columns {missing_counts})")
    if missing:
        raise DataError(f"{source}: missing column(s) {missing}")
    table = trials.reset_index(drop=True).copy()
    unknown = sorted(set(table["task"].astype(str)) - set(config.task_names))
    if unknown:
        row = int(np.flatnonzero(~table["task"].astype(str).isin(config.task_names))[0])
        raise DataError(
            f"{source}: row {row}: unknown task(s) {unknown}; the config defines {config.task_names}"
        )
    table["task"] = table["task"].astype(str)
    _fill_team_columns(table, types, missing_counts, source)
    table["completion_s"] = pd.to_numeric(table["completion_s"], errors="coerce").astype(float)
    if "completed" not in table.columns:
        table["completed"] = np.isfinite(table["completion_s"].to_numpy())
    table["completed"] = table["completed"].fillna(False).astype(bool)
    table["failure"] = table["failure"].fillna("").astype(str) if "failure" in table.columns else ""
    _check_times(table, source)
    _check_duplicates(table, source)
    return table


def _fill_team_columns(table: pd.DataFrame, types: list[str], missing_counts: list[str], source: str) -> None:
    """Derive counts from team_id (or team_id from counts); they must agree when both are given."""
    if missing_counts:
        try:
            counts = [parse_team(str(t), len(types)) for t in table["team_id"]]
        except ValueError as exc:
            raise DataError(f"{source}: column team_id: {exc}") from None
        table[types] = np.array(counts, dtype=np.int64).reshape(len(table), len(types))
    counts = table[types].to_numpy()
    if counts.size and (np.any(counts < 0) or not np.all(np.equal(np.mod(counts, 1), 0))):
        bad = np.argwhere((counts < 0) | (np.mod(counts, 1) != 0))[0]
        raise DataError(
            f"{source}: row {bad[0]}, column {types[bad[1]]}: agent counts must be "
            f"non-negative integers, got {counts[bad[0], bad[1]]}"
        )
    table[types] = counts.astype(np.int64)
    ids = [team_id(row) for row in table[types].to_numpy()]
    if "team_id" in table.columns:
        mismatch = np.flatnonzero(table["team_id"].astype(str).to_numpy() != np.array(ids, dtype=object))
        if len(mismatch):
            row = int(mismatch[0])
            raise DataError(
                f"{source}: row {row}: team_id {table['team_id'].iloc[row]!r} disagrees "
                f"with the count columns ({ids[row]})"
            )
    table["team_id"] = ids


def _check_times(table: pd.DataFrame, source: str) -> None:
    """Completion times are >= 0, and a completed trial has a finite one."""
    times = table["completion_s"].to_numpy()
    negative = np.flatnonzero(times < 0)
    if len(negative):
        row = int(negative[0])
        raise DataError(f"{source}: row {row}, column completion_s: negative time {times[row]}")
    unknown = np.flatnonzero(table["completed"].to_numpy() & ~np.isfinite(times))
    if len(unknown):
        row = int(unknown[0])
        raise DataError(
            f"{source}: row {row}, column completion_s: completed trial without a finite "
            f"completion time ({times[row]})"
        )


def repeated_trial(table: pd.DataFrame) -> tuple[int, str] | None:
    """The first (task, team, trial) seen twice, which would count double, or None.

    Parameters
    ----------
    table : DataFrame
        Columns task, team_id and trial.

    Returns
    -------
    (int, str) or None
        The row of the repeat and a description of it.

    Examples
    --------
    >>> import pandas as pd
    >>> table = pd.DataFrame({"task": ["look"] * 3, "team_id": ["1-0"] * 3, "trial": [0, 1, 0]})
    >>> repeated_trial(table)
    (2, "trial 0 of team 1-0 at task 'look' appears twice")
    >>> repeated_trial(table.iloc[:2]) is None
    True
    """
    dupes = table.duplicated(["task", "team_id", "trial"], keep="first").to_numpy()
    if not dupes.any():
        return None
    row = int(np.flatnonzero(dupes)[0])
    return row, (
        f"trial {table['trial'].iloc[row]} of team {table['team_id'].iloc[row]} at task "
        f"{table['task'].iloc[row]!r} appears twice"
    )


def _check_duplicates(table: pd.DataFrame, source: str) -> None:
    """Each (task, team, trial) appears once."""
    repeat = repeated_trial(table)
    if repeat is not None:
        raise DataError(f"{source}: row {repeat[0]}: {repeat[1]}")


def _distinct_failures(reasons: pd.Series) -> str:
    """The distinct non-empty failure reasons of a group, joined by '; '."""
    return "; ".join(dict.fromkeys(r for r in reasons if r))


def _warn_unreachable(need: dict[int, int], rule: str, p_min: float, confidence: float) -> None:
    """Warn when n trials are too few for the rule ever to label a team valid."""
    for n, k in need.items():
        if k > n:
            warnings.warn(
                f"labeling: with {n} trials per team the {rule} rule at confidence "
                f"{confidence} can never reach P >= {p_min}; every such team is labelled "
                "invalid (run more trials or use k_of_n)",
                stacklevel=3,
            )


def label_table(
    trials: pd.DataFrame, labels: pd.DataFrame, config: ExperimentConfig, model: CapabilityModel | None = None
) -> pd.DataFrame:
    """The paper's Table III: per task its teams, completion times, threshold, valid teams, errors.

    Parameters
    ----------
    trials : DataFrame
        The trials table.
    labels : DataFrame
        The labels table (`label_trials`).
    config : ExperimentConfig
        The agent types, tasks and thresholds.
    model : CapabilityModel, optional
        When given, its error count and rate on each task's labelled teams are added.

    Returns
    -------
    DataFrame
        One row per task: task, n_teams, n_trials, n_completed, n_failed, min_s, max_s, mean_s
        (NaN when no trial completed), threshold_s, n_valid and, with a model, n_errors and error.

    Raises
    ------
    DataError
        When a table is malformed, or the model's agent types or tasks do not match the config.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> import numpy as np
    >>> import pandas as pd
    >>> trials = pd.DataFrame(
    ...     {
    ...         "task": ["look"] * 10,
    ...         "team_id": ["1-0"] * 5 + ["2-0"] * 5,
    ...         "trial": list(range(5)) * 2,
    ...         "completion_s": [1.5, 2.0, 2.5, 3.0, 4.0, 1.0, 1.5, np.nan, np.nan, 2.0],
    ...     }
    ... )
    >>> table = label_table(trials, label_trials(trials, config), config)
    >>> columns = ["task", "n_teams", "n_trials", "n_completed", "min_s", "max_s", "n_valid"]
    >>> table[columns].to_dict("records")[0]  # doctest: +NORMALIZE_WHITESPACE
    {'task': 'look', 'n_teams': 2, 'n_trials': 10, 'n_completed': 8, 'min_s': 1.0, 'max_s': 4.0,
     'n_valid': 1}
    """
    table = normalise_trials(trials, config)
    thresholds = task_thresholds(config)
    missing = [c for c in ("task", "valid", *config.agent_type_names) if c not in labels.columns]
    if missing:
        raise DataError(f"labels table: missing column(s) {missing}")
    rows = []
    for task in config.task_names:
        mine = table[table["task"] == task]
        done = mine.loc[mine["completed"], "completion_s"]
        task_labels = labels[labels["task"] == task]
        row = {
            "task": task,
            "n_teams": int(mine["team_id"].nunique()),
            "n_trials": len(mine),
            "n_completed": int(mine["completed"].sum()),
            "n_failed": int((mine["failure"] != "").sum()),
            "min_s": _stat(done, "min"),
            "max_s": _stat(done, "max"),
            "mean_s": _stat(done, "mean"),
            "threshold_s": thresholds[task],
            "n_valid": int(task_labels["valid"].sum()),
        }
        if model is not None:
            row.update(_model_error(model, task_labels, task, config))
        rows.append(row)
    return pd.DataFrame(rows)


def _stat(values: pd.Series, how: str) -> float:
    """min/max/mean of completion times, NaN when no trial completed."""
    return float(getattr(values, how)()) if len(values) else float("nan")


def _model_error(
    model: CapabilityModel, task_labels: pd.DataFrame, task: str, config: ExperimentConfig
) -> dict[str, float | int]:
    """The model's error count and rate on one task's labelled teams."""
    if set(model.agent_types) != set(config.agent_type_names) or task not in model.tasks:
        raise DataError(
            f"model does not match the config: model agent types {list(model.agent_types)}"
            f" vs config {config.agent_type_names}; task {task!r} in model tasks "
            f"{list(model.tasks)}?"
        )
    if task_labels.empty:
        return {"n_errors": 0, "error": float("nan")}
    teams = task_labels[list(model.agent_types)].to_numpy()
    predicted = model.predict(teams, [task] * len(teams))
    errors = int(np.sum(predicted != task_labels["valid"].to_numpy(dtype=bool)))
    return {"n_errors": errors, "error": errors / len(teams)}


def replay_sequential(trials: pd.DataFrame, config: ExperimentConfig) -> pd.DataFrame:
    """The trials a sequential rule would have run: each team's first trials up to its decision.

    Replays a recorded trials table (e.g. one run with ``sequential: none``) under the config's
    ``labeling.sequential``: labelling the result gives the labels the sweep would have produced.

    Parameters
    ----------
    trials : DataFrame
        A trials table (see `capreq.trials.normalise_trials`).
    config : ExperimentConfig
        The tasks' thresholds, the labeling rule and N = ``sim.trials``.

    Returns
    -------
    DataFrame
        The kept rows of `trials` (same columns), in their order.

    Examples
    --------
    >>> import numpy as np
    >>> import pandas as pd
    >>> from capreq.config import example_config
    >>> config = example_config()  # 2 trials, 0.8: both must succeed
    >>> trials = pd.DataFrame({"task": ["look"] * 2, "team_id": ["1-0"] * 2, "trial": [0, 1],
    ...                        "completion_s": [np.nan, 1.0]})
    >>> replay_sequential(trials, config)["trial"].tolist()  # the first failure decides
    [0]
    """
    rule = StoppingRule.from_config(config)
    table = normalise_trials(trials, config)
    thresholds = task_thresholds(config)
    success = (table["completed"] & (table["completion_s"] <= table["task"].map(thresholds))).to_numpy()
    keep = np.zeros(len(table), dtype=bool)
    for _, rows in table.groupby(["task", "team_id"], sort=False).indices.items():
        order = rows[np.argsort(table["trial"].to_numpy()[rows], kind="stable")]
        _, used = sequential_decision(rule, success[order])
        keep[order[:used]] = True
    return trials.reset_index(drop=True)[keep]
