"""What an experiment folder holds: the stages' artifacts by name and the other fixed names.

Every layer that reads or writes an experiment's files takes their names from here (the ground, so
`viz`, `experiment`, `bench` and the commands may all import it): `ARTIFACTS` and `artifact_path`
for what the stages write (docs/architecture.md has the table of which stage writes what), the
named constants below for the rest of the folder. Names only: this module imports nothing heavy,
so the command line may use it while it is being built (`capreq.model.load_model` reads the model).
`capreq.pipeline` re-exports `ARTIFACTS` and `artifact_path`.
"""

from __future__ import annotations

from pathlib import Path

# Artifact name -> path relative to the experiment dir. Names ending in "/" are folders; their
# digest covers every file below them. The stages' cache keys and results use these names.
ARTIFACTS: dict[str, str] = {
    "teams": "teams.parquet",
    "trials": "trials.parquet",
    "labels": "labels.parquet",
    "capabilities": "capabilities.parquet",
    "requirements": "requirements.parquet",
    "model": "model.json",
    "learn_report": "learn_report.json",
    "label_table": "label_table.parquet",
    "bootstrap": "bootstrap.json",
    "plan": "plan.parquet",
    "routes": "routes.parquet",
    "allocation_report": "allocation_report.json",
    "execution": "execution.parquet",
    "execution_report": "execution_report.json",
    "recordings": "recordings/",
    "report": "report/",
}

# The rest of an experiment folder (no stage's artifact: not digested, in no cache key).
TRIAL_ROWS_DIR = "trials.d"  # the simulate stage's finished trials: trials.d/<task>/<team>/<trial>.json
TRACES_DIR = "traces"  # MCAP trial logs: traces/<task>/<team>/<trial>.mcap
TRIALS_SOURCE_FILE = "trials_source.json"  # where trials.parquet came from (simulated or imported)
PROVENANCE_DIR = "provenance"  # provenance/<stage>.json: what a stage's artifacts were made from
SUMMARY_FILE = "run_summary.json"  # the last run: what ran, what came from cache, why
RUNS_DIR = "runs"  # the run history: runs/<UTC stamp>.json and .log
CACHE_DIR = ".cache"  # Prefect's cache records
ACTIVE_ROUNDS_FILE = "active_rounds.parquet"  # sampling.strategy active: each round's teams, implied ones
LOCK_FILE = ".capreq.lock"  # one pipeline run per experiment folder at a time
VIEWS_DIR = "views"  # `capreq view` writes here, apart from the visualize stage's recordings/
# The visualize stage's recordings, in recordings/ (a trial's own: trial_<task>_<team>[_<trial>].rrd).
RECORDING_FILES: dict[str, str] = {"model": "model.rrd", "trials": "trials.rrd", "plan": "plan.rrd"}

# An evaluation's folder (`capreq evaluate`, the evaluation flow): result name -> file.
EVALUATION_FILES: dict[str, str] = {
    "table": "evaluation.parquet",
    "figure": "error_distribution.png",
    "timing": "timing.md",
    "pattern": "pattern.json",  # only with sparsity-pattern runs
    "recording": "recordings/evaluation.rrd",
}
EVALUATION_FILE = EVALUATION_FILES["table"]


def artifact_path(exp_dir: str | Path, name: str) -> Path:
    """Where artifact `name` lives under an experiment dir.

    Parameters
    ----------
    exp_dir : str or Path
        The experiment's folder (``config.experiment_dir()``: data_dir / experiment).
    name : str
        An artifact name, a key of ARTIFACTS ("trials", "model", "recordings", ...).

    Returns
    -------
    Path
        The file, or the folder for "recordings" and "report"; it need not exist.

    Raises
    ------
    KeyError
        When `name` is not an artifact; the message lists the known ones.

    Examples
    --------
    >>> artifact_path("data/demo", "model").as_posix()
    'data/demo/model.json'
    >>> artifact_path("data/demo", "recordings").as_posix()
    'data/demo/recordings'
    """
    if name not in ARTIFACTS:
        raise KeyError(f"unknown artifact {name!r}; known: {sorted(ARTIFACTS)}")
    return Path(exp_dir) / ARTIFACTS[name].rstrip("/")
