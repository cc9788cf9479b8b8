"""Where an experiment's trials came from: simulated, or imported from a real rig's table.

The experiment folder keeps ``trials_source.json`` beside ``trials.parquet``: ``{"source":
"simulated"}``, or ``"imported"`` with the input file, its digest and the digest of the trials
table written from it. A table that grew by ``import-trials --append`` also lists its ``origins``,
one per part in the table's order (``simulated``, or ``imported`` with its file), each with its
count of trials (`trials_origins`, `describe_trials_source`). `kept_imported_trials` is what the
simulate stage asks before it runs: an experiment holding imported trials is never simulated over;
it is labelled, learned and planned from its table, or refused with a named error when the table
or the config no longer fit the import.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import pandas as pd

from capreq.artifacts import TRIALS_SOURCE_FILE, artifact_path
from capreq.config import ExperimentConfig
from capreq.errors import ConfigError, DataError
from capreq.io import file_digest, read_json, read_parquet, write_json


def record_trials_source(
    exp_dir: str | Path,
    source: Literal["simulated", "imported"],
    *,
    config: ExperimentConfig,
    input_file: str | Path | None = None,
    origins: list[dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """Write ``trials_source.json`` for the trials table now in `exp_dir` (atomically).

    Parameters
    ----------
    exp_dir : str or Path
        The experiment's folder; its ``trials.parquet`` must exist.
    source : {"simulated", "imported"}
        Where the table came from.
    config : ExperimentConfig
        Its agent types and tasks are recorded (an imported table is checked against them later).
    input_file : str or Path, optional
        The imported file (required for "imported"); its path and digest are recorded.
    origins : list of dict, optional
        The parts of a table that grew by appending (`trials_origins`), recorded as given.

    Returns
    -------
    dict
        What was written.

    Examples
    --------
    >>> import pathlib
    >>> import tempfile
    >>> import pandas as pd
    >>> from capreq.config import example_config
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     pd.DataFrame({"task": ["look"]}).to_parquet(pathlib.Path(tmp) / "trials.parquet")
    ...     record = record_trials_source(tmp, "simulated", config=example_config())
    ...     again = read_trials_source(tmp)
    >>> record["source"], record == again
    ('simulated', True)
    """
    exp_dir = Path(exp_dir)
    record: dict[str, Any] = {
        "source": source,
        "trials_digest": file_digest(artifact_path(exp_dir, "trials")),
        "agent_types": list(config.agent_type_names),
        "tasks": list(config.task_names),
    }
    if source == "imported":
        if input_file is None:
            raise ValueError("an imported trials source needs its input_file")
        record["file"] = str(Path(input_file).resolve())
        record["file_digest"] = file_digest(input_file)
    if origins is not None:
        record["origins"] = origins
    write_json(record, exp_dir / TRIALS_SOURCE_FILE)
    return record


def trials_origins(
    previous: dict[str, Any] | None, kept: int, input_file: str | Path, added: int
) -> list[dict[str, Any]]:
    """The parts of a trials table that `added` rows of `input_file` were appended to.

    Parameters
    ----------
    previous : dict or None
        The table's source record before the append (None: not recorded).
    kept : int
        The rows the table held before.
    input_file : str or Path
        The appended file (its path and digest are recorded).
    added : int
        Its rows.

    Returns
    -------
    list of dict
        The previous parts (its own origins, or the previous record as one part: "simulated",
        "imported" with its file, or "unrecorded"), then the appended file's.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     more = Path(tmp) / "results.csv"
    ...     _ = more.write_text("task,team,trial,completion_s\\n")
    ...     origins = trials_origins({"source": "simulated"}, 365, more, 10)
    >>> [(o["source"], o["trials"]) for o in origins]
    [('simulated', 365), ('imported', 10)]
    >>> describe_trials_source({"source": "imported", "origins": origins})
    'simulated (365 trials) and imported from results.csv (10 trials)'
    """
    if previous is not None and isinstance(previous.get("origins"), list):
        parts = [dict(part) for part in previous["origins"]]
    elif previous is None:
        parts = [{"source": "unrecorded", "trials": kept}]
    else:
        part = {"source": previous["source"], "trials": kept}
        part.update({key: previous[key] for key in ("file", "file_digest") if key in previous})
        parts = [part]
    new = {"source": "imported", "trials": added}
    new.update({"file": str(Path(input_file).resolve()), "file_digest": file_digest(input_file)})
    return [*parts, new]


def describe_trials_source(record: dict[str, Any]) -> str:
    """Where a table's trials came from, in words ("simulated", "imported from rig.csv", or its parts).

    Examples
    --------
    >>> describe_trials_source({"source": "imported", "file": "/rig/rig.csv"})
    'imported from rig.csv'
    """
    parts = record.get("origins")
    if not isinstance(parts, list):
        return _describe_part(record)
    return " and ".join(f"{_describe_part(part)} ({part.get('trials', '?')} trials)" for part in parts)


def _describe_part(part: dict[str, Any]) -> str:
    """One origin in words."""
    source = str(part.get("source", "?"))
    return f"{source} from {Path(part.get('file', '?')).name}" if source == "imported" else source


def read_trials_source(exp_dir: str | Path) -> dict[str, Any] | None:
    """The recorded trials source of an experiment, or None when none was recorded.

    Raises
    ------
    DataError
        When the file does not hold a source record.
    """
    path = Path(exp_dir) / TRIALS_SOURCE_FILE
    if not path.exists():
        return None
    try:
        record = read_json(path)
    except ValueError as exc:
        raise DataError(f"{path}: not a trials source record: {exc}") from None
    if not isinstance(record, dict) or record.get("source") not in ("simulated", "imported"):
        raise DataError(f"{path}: not a trials source record (expected source simulated or imported)")
    return record


def refuse_imported(exp_dir: str | Path, command: str) -> None:
    """Raise a DataError when `exp_dir` holds imported trials that `command` would simulate over.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     refuse_imported(tmp, "capreq simulate")  # nothing recorded: simulating is fine
    """
    record = read_trials_source(exp_dir)
    if record is not None and record["source"] == "imported":
        raise DataError(
            f"{artifact_path(exp_dir, 'trials')}: {describe_trials_source(record)}; "
            f"{command} never simulates over imported trials: use another experiment name "
            "(--set experiment=NAME), or `capreq run CONFIG` to label, learn and plan from them"
        )


def kept_imported_trials(config: ExperimentConfig, exp_dir: str | Path) -> pd.DataFrame | None:
    """The experiment's imported trials, checked against the import and the config; None if not imported.

    The simulate stage calls this first: a table of imported trials is kept as it is (labelled,
    learned and planned from), never simulated over.

    Parameters
    ----------
    config : ExperimentConfig
        The config of the run.
    exp_dir : str or Path
        The experiment's folder.

    Returns
    -------
    DataFrame or None
        The imported trials table, or None when the experiment's trials are simulated (or no
        source is recorded).

    Raises
    ------
    DataError
        When the imported table is gone or changed since the import.
    ConfigError
        When the config asks for something else: other agent types, a task without imported
        trials or imported trials of a task it lacks, or a `sim.evaluator` to run trials with.

    Examples
    --------
    >>> import pathlib
    >>> import tempfile
    >>> from capreq.config import example_config
    >>> from capreq.errors import ConfigError
    >>> from capreq.io import write_parquet
    >>> config = example_config()
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     rig = pathlib.Path(tmp) / "rig.csv"
    ...     _ = rig.write_text("task,team,trial,completion_s\\nlook,1-0,0,2.5\\nfetch,0-1,0,9.0\\n")
    ...     from capreq.trials import import_trials
    ...     _ = write_parquet(import_trials(rig, config), pathlib.Path(tmp) / "trials.parquet")
    ...     _ = record_trials_source(tmp, "imported", config=config, input_file=rig)
    ...     kept = kept_imported_trials(config, tmp)
    ...     try:
    ...         kept_imported_trials(config.model_copy(update={"tasks": config.tasks[:1]}), tmp)
    ...     except ConfigError as exc:
    ...         error = str(exc)
    >>> len(kept), error  # doctest: +ELLIPSIS
    (2, "the experiment's trials were imported from rig.csv: the imported trials cover task(s) ['fetch'] ...")
    """
    exp_dir = Path(exp_dir)
    record = read_trials_source(exp_dir)
    if record is None or record["source"] != "imported":
        return None
    origin = f"the experiment's trials were {describe_trials_source(record)}"
    advice = "import again (capreq import-trials FILE CONFIG --force) or use another experiment name"
    path = artifact_path(exp_dir, "trials")
    if not path.exists():
        raise DataError(f"{path}: missing, but {origin}; {advice}")
    if file_digest(path) != record.get("trials_digest"):
        raise DataError(f"{path}: changed since it was imported ({origin}); {advice}")
    if config.sim.evaluator is not None:
        raise ConfigError(f"sim.evaluator: set, but {origin}; they are never simulated over: {advice}")
    if list(config.agent_type_names) != record.get("agent_types"):
        raise ConfigError(
            f"agent_types: {config.agent_type_names} differ from the {record.get('agent_types')} "
            f"recorded when {origin[4:]}; {advice}"
        )
    trials = read_parquet(path)
    extra = sorted(set(trials["task"]) - set(config.task_names))
    if extra:
        raise ConfigError(
            f"{origin}: the imported trials cover task(s) {extra} the config does not define; {advice}"
        )
    uncovered = [t for t in config.task_names if t not in set(trials["task"])]
    if uncovered:
        raise ConfigError(f"tasks[{uncovered[0]}]: no imported trial, and {origin}; {advice}")
    return trials
