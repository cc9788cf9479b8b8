"""The paper's case study without Prefect: sample -> simulate -> label -> learn, plus its story checks.

The sample and simulate stages are here; labelling and learning are `_learned.py`, the story
checks `_story.py`. What these functions write is what the stages write, with each stage's
provenance (`capreq.pipeline.record_provenance`, by the command named in `by`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from capreq.artifacts import artifact_path
from capreq.config import ExperimentConfig
from capreq.experiment._learned import learn_from_trials, write_learned
from capreq.experiment._story import story_checks
from capreq.io import write_parquet
from capreq.model import CapabilityModel
from capreq.pipeline import record_provenance
from capreq.sim import Progress, run_sweep
from capreq.trials import record_trials_source, refuse_imported, sample_teams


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
