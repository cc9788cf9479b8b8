"""The paper's case study without Prefect: sample -> simulate -> label -> learn, plus its story checks.

What these functions write is what the stages write, with each stage's provenance
(`capreq.pipeline.record_provenance`, by the command named in `by`): `capreq doctor` then knows
who rewrote the learn artifacts of a folder a run made, and a command reading the model knows
which trials it came from. Labelling and learning are computed before anything is written
(`learn_from_trials`, then `write_learned`), so a refusal leaves the folder as it was.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from capreq.artifacts import artifact_path
from capreq.config import ExperimentConfig
from capreq.io import write_bytes_atomic, write_json, write_parquet
from capreq.learn import bootstrap_from_labels, implied_counts, learn_from_labels
from capreq.model import CapabilityModel
from capreq.pipeline import record_provenance
from capreq.sim import Progress, can_lift, run_sweep
from capreq.trials import (
    label_table,
    label_trials,
    record_trials_source,
    refuse_imported,
    sample_teams,
    task_space,
)


@dataclass
class CaseStudy:
    """Everything one case-study run produced (also written under the experiment folder).

    Attributes
    ----------
    teams : DataFrame
        The sampled teams (teams.parquet).
    trials : DataFrame
        Every trial (trials.parquet).
    labels : DataFrame
        The validity labels (labels.parquet).
    model : CapabilityModel
        The learned A and b (model.json, capabilities.parquet, requirements.parquet).
    report : dict
        The learn report (learn_report.json).
    label_table : DataFrame
        The paper's Table III (label_table.parquet).
    story : dict of str to bool
        The outcome of `story_checks`.
    """

    teams: pd.DataFrame
    trials: pd.DataFrame
    labels: pd.DataFrame
    model: CapabilityModel
    report: dict[str, Any]
    label_table: pd.DataFrame
    story: dict[str, bool] = field(default_factory=dict)


@dataclass
class Learned:
    """The label and learn stages' results, computed before any is written (`learn_from_trials`).

    Attributes
    ----------
    labels : DataFrame
        The validity labels (labels.parquet).
    model : CapabilityModel
        The learned A and b (model.json, capabilities.parquet, requirements.parquet).
    report : dict
        The learn report (learn_report.json).
    label_table : DataFrame
        The paper's Table III (label_table.parquet).
    bootstrap : dict
        The ``learning.bootstrap`` refits (bootstrap.json; n_boot 0 without them).
    """

    labels: pd.DataFrame
    model: CapabilityModel
    report: dict[str, Any]
    label_table: pd.DataFrame
    bootstrap: dict[str, Any]


def sample_and_simulate(
    config: ExperimentConfig,
    out_dir: Path | None = None,
    workers: int | None = None,
    progress: Progress | None = None,
    *,
    by: str = "capreq simulate",
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The sample and simulate stages: teams.parquet and trials.parquet (+ trials.d/, traces/).

    Parameters
    ----------
    config : ExperimentConfig
        The experiment config; the teams are drawn with ``numpy.random.default_rng(config.seed)``.
    out_dir : Path, optional
        Where the artifacts go (default ``config.experiment_dir()``).
    workers : int, optional
        Worker processes of the sweep (default ``sim.workers``).
    progress : callable, optional
        ``progress(done, total)`` after every trial.
    by : str, default "capreq simulate"
        The command recorded as the writer of the teams and trials (their provenance).

    Returns
    -------
    teams : DataFrame
        The teams table (`capreq.trials.sample_teams`).
    trials : DataFrame
        The trials table (`capreq.sim.run_sweep`).

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> import pathlib
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     teams, trials = sample_and_simulate(config, pathlib.Path(tmp))
    >>> teams["team_id"].tolist(), len(trials)  # 17 of 20 trials: a team stops once its label is decided
    (['0-1', '0-2', '1-0', '1-1', '1-2', '2-0', '2-1', '2-2', '0-1', '0-2'], 17)
    """
    out_dir = Path(out_dir) if out_dir is not None else config.experiment_dir()
    refuse_imported(out_dir, "sampling and simulating")
    teams = sample_teams(config, np.random.default_rng(config.seed))
    write_parquet(teams, artifact_path(out_dir, "teams"))
    record_provenance(out_dir, "sample", by=by)
    trials = run_sweep(config, teams, out_dir, workers=workers, progress=progress)
    write_parquet(trials, artifact_path(out_dir, "trials"))
    record_trials_source(out_dir, "simulated", config=config)
    record_provenance(out_dir, "simulate", by=by)
    return teams, trials


def run_case_study(
    config: ExperimentConfig,
    *,
    out_dir: Path | None = None,
    workers: int | None = None,
    progress: Progress | None = None,
) -> CaseStudy:
    """The paper's case study without Prefect: sample, simulate, label and learn, then the story checks.

    Every stage's artifact is written under `out_dir`: teams.parquet, trials.parquet (with
    trials.d/ and, with ``sim.log_traces``, traces/), labels.parquet, capabilities.parquet,
    requirements.parquet, model.json, learn_report.json, label_table.parquet and bootstrap.json,
    with each stage's provenance (by "capreq casestudy").

    Parameters
    ----------
    config : ExperimentConfig
        The experiment config.
    out_dir : Path, optional
        Where the artifacts go (default ``config.experiment_dir()``).
    workers : int, optional
        Worker processes of the sweep (default ``sim.workers``).
    progress : callable, optional
        ``progress(done, total)`` after every trial.

    Returns
    -------
    CaseStudy
        The tables, the model, the learn report and the story checks.

    Raises
    ------
    DataError, ConfigError
        From the stages (bad teams, labels that leave a required capability unbounded, ...).

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> import pathlib
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     study = run_case_study(config, out_dir=pathlib.Path(tmp))
    ...     written = sorted(path.name for path in pathlib.Path(tmp).iterdir())
    >>> invalid = study.labels[~study.labels["valid"]]  # every other team is valid
    >>> invalid[["task", "team_id", "n_success"]].to_dict("list")
    {'task': ['look', 'look', 'fetch'], 'team_id': ['0-1', '0-2', '0-1'], 'n_success': [0, 0, 0]}
    >>> study.model.A.tolist(), study.model.b.tolist(), study.story
    ([[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.0], [0.0, 2.0]], {'perception': True})
    >>> written  # doctest: +NORMALIZE_WHITESPACE
    ['bootstrap.json', 'capabilities.parquet', 'label_table.parquet', 'labels.parquet',
     'learn_report.json', 'model.json', 'provenance', 'requirements.parquet', 'teams.parquet',
     'trials.d', 'trials.parquet', 'trials_source.json']
    """
    out_dir = Path(out_dir) if out_dir is not None else config.experiment_dir()
    teams, trials = sample_and_simulate(config, out_dir, workers, progress, by="capreq casestudy")
    learned = learn_from_trials(trials, config)
    write_learned(learned, out_dir, by="capreq casestudy")
    model = learned.model
    return CaseStudy(
        teams, trials, learned.labels, model, learned.report, learned.label_table, story_checks(model, config)
    )


def story_checks(
    model: CapabilityModel, config: ExperimentConfig, *, perception: str = "P", light: str = "ML"
) -> dict[str, bool]:
    """The paper's qualitative findings, stated in terms of the agent types' physics (not their names).

    - perception: every type with the longest perception range learns more `perception` than every
      type with the shortest range (paper: smallbot 2 and largebot 3 over smallbot 1 and largebot 1);
    - light: among the types that lift light blocks, the fastest light picker learns more `light`
      manipulation than the slowest (paper: largebot 2 over largebot 3).

    Parameters
    ----------
    model : CapabilityModel
        The learned model.
    config : ExperimentConfig
        The agent types' physics (perception ranges, manipulation, pick times).
    perception : str, default "P"
        Name of the perception capability.
    light : str, default "ML"
        Name of the light-manipulation capability.

    Returns
    -------
    dict of str to bool
        "perception" and "light" for the capabilities the model has; a check is False when the
        types do not differ in that physics at all, and "light" is left out when fewer than two
        types lift light blocks or their pick times are equal.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> import numpy as np
    >>> from capreq.model import CapabilityModel
    >>> A, b = np.array([[0.8, 0.2], [0.0, 1.0]]), np.array([[1.0, 0.0], [0.0, 2.0]])
    >>> model = CapabilityModel(("scout", "lifter"), ("P", "ML"), ("look", "fetch"), A, b)
    >>> story_checks(model, config)  # the scout sees farther and learned more P; no "light": one light lifter
    {'perception': True}
    """
    out: dict[str, bool] = {}
    types = list(model.agent_types)
    by_name = {a.name: a for a in config.agent_types}
    if perception in model.capabilities:
        row = model.A[model.capabilities.index(perception)]
        ranges = np.array([by_name[t].perception_range_m for t in types])
        far, near = row[ranges == ranges.max()], row[ranges == ranges.min()]
        out["perception"] = bool(ranges.max() > ranges.min() and far.min() > near.max())
    if light in model.capabilities:
        row = model.A[model.capabilities.index(light)]
        lifters = [k for k, t in enumerate(types) if can_lift(by_name[t], "light")]
        times = [by_name[types[k]].pick_time_s.get("light", np.inf) for k in lifters]
        if len(lifters) >= 2 and min(times) < max(times):
            fast, slow = lifters[int(np.argmin(times))], lifters[int(np.argmax(times))]
            out["light"] = bool(row[fast] > row[slow])
    return out


def matrix_tables(model: CapabilityModel) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(A^T: agent types x capabilities, b^T: tasks x capabilities), like the paper's Tables IV-V.

    Parameters
    ----------
    model : CapabilityModel
        The learned model.

    Returns
    -------
    a_table : DataFrame
        A transposed, indexed by agent type, one column per capability.
    b_table : DataFrame
        b transposed, indexed by task, one column per capability.

    Examples
    --------
    >>> import numpy as np
    >>> from capreq.model import CapabilityModel
    >>> A, b = np.array([[0.8, 0.2]]), np.array([[1.0]])
    >>> model = CapabilityModel(("scout", "lifter"), ("P",), ("look",), A, b)
    >>> a_table, b_table = matrix_tables(model)
    >>> a_table.to_dict(), b_table.to_dict()
    ({'P': {'scout': 0.8, 'lifter': 0.2}}, {'P': {'look': 1.0}})
    """
    a_table = pd.DataFrame(model.A.T, index=list(model.agent_types), columns=list(model.capabilities))
    b_table = pd.DataFrame(model.b.T, index=list(model.tasks), columns=list(model.capabilities))
    return a_table, b_table


def learn_from_trials(trials: pd.DataFrame, config: ExperimentConfig) -> Learned:
    """The label and learn stages' results from a trials table, computed without writing anything.

    Parameters
    ----------
    trials : DataFrame
        The trials table (simulated or imported).
    config : ExperimentConfig
        The experiment config.

    Returns
    -------
    Learned
        The labels, the model, the learn report, the label table and the bootstrap refits.

    Raises
    ------
    DataError, ConfigError, UnboundedError
        From labelling and learning (a task that requires a capability but has no valid team, ...).
    """
    labels = label_trials(trials, config)
    model, report = learn_from_labels(labels, config)
    implied = implied_counts(config, [task_space(config, t) for t in config.tasks], labels)
    table = label_table(trials, labels, config, model).merge(implied, on="task", how="left")
    # learning.bootstrap refits on the runner's worker count, as the learn stage (n_boot 0 when unset)
    boot = bootstrap_from_labels(labels, config, workers=config.runner.workers)
    return Learned(labels, model, report, table, boot)


def write_learned(learned: Learned, exp_dir: str | Path, *, by: str) -> None:
    """Write the label and learn stages' artifacts (atomically) and record their provenance.

    The trials they came from are the experiment's trials.parquet as it is on disk: write it first.

    Parameters
    ----------
    learned : Learned
        What `learn_from_trials` computed.
    exp_dir : str or Path
        The experiment's folder.
    by : str
        The command recorded as their writer ("capreq import-trials --learn", ...).
    """
    model = learned.model
    write_parquet(learned.labels, artifact_path(exp_dir, "labels"))
    record_provenance(exp_dir, "label", by=by)
    write_parquet(model.capability_table(), artifact_path(exp_dir, "capabilities"))
    write_parquet(model.requirement_table(), artifact_path(exp_dir, "requirements"))
    write_bytes_atomic(artifact_path(exp_dir, "model"), model.to_json().encode())
    write_json(learned.report, artifact_path(exp_dir, "learn_report"))
    write_parquet(learned.label_table, artifact_path(exp_dir, "label_table"))
    write_json(learned.bootstrap, artifact_path(exp_dir, "bootstrap"))
    record_provenance(exp_dir, "learn", by=by)


def label_and_learn(
    trials: pd.DataFrame,
    config: ExperimentConfig,
    exp_dir: str | Path,
    *,
    by: str = "capreq.experiment.label_and_learn",
) -> tuple[pd.DataFrame, CapabilityModel, dict[str, Any], pd.DataFrame]:
    """The label and learn stages without Prefect, writing their artifacts under exp_dir (atomically).

    Everything is computed before the first file is written: a refusal (a task with no valid
    team, ...) leaves `exp_dir` as it was.

    Parameters
    ----------
    trials : DataFrame
        The trials table (simulated or imported); the experiment's trials.parquet, when it has one,
        is recorded as what the labels came from.
    config : ExperimentConfig
        The experiment config.
    exp_dir : str or Path
        The experiment's folder: labels.parquet, capabilities.parquet, requirements.parquet,
        model.json, learn_report.json, label_table.parquet and bootstrap.json are written there.
    by : str, optional
        The command recorded as their writer.

    Returns
    -------
    labels : DataFrame
        The labels (`capreq.trials.label_trials`).
    model : CapabilityModel
        The learned model.
    report : dict
        The learn report.
    label_table : DataFrame
        The paper's Table III (`capreq.trials.label_table`).

    Raises
    ------
    DataError, ConfigError
        From labelling and learning.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> import pathlib
    >>> import tempfile
    >>> import pandas as pd
    >>> trials = pd.DataFrame(
    ...     {
    ...         "task": ["look"] * 4 + ["fetch"] * 4,
    ...         "team_id": ["1-0", "1-0", "0-1", "0-1", "0-1", "0-1", "0-2", "0-2"],
    ...         "trial": [0, 1] * 4,
    ...         "completion_s": [2.5, 3.0, 13.5, 14.0, 19.0, 18.5, 10.0, 8.5],
    ...     }
    ... )
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     labels, model, report, table = label_and_learn(trials, config, tmp)
    >>> labels[["task", "team_id", "valid"]].to_dict("list")  # doctest: +NORMALIZE_WHITESPACE
    {'task': ['look', 'look', 'fetch', 'fetch'], 'team_id': ['1-0', '0-1', '0-1', '0-2'],
     'valid': [True, False, False, True]}
    >>> model.A.tolist(), table["n_valid"].tolist()
    ([[1.0, 0.0], [0.0, 1.0]], [1, 1])
    """
    learned = learn_from_trials(trials, config)
    write_learned(learned, exp_dir, by=by)
    return learned.labels, learned.model, learned.report, learned.label_table
