"""Import real trial results (CSV or Parquet) as the trials table the simulator produces.

Input columns: ``task``, the team (one count column per agent type, or ``team`` / ``team_id`` like
"0-1-0-2-1" in config order), ``trial``, ``completion_s`` (empty for a trial that did not finish);
optional ``completed`` (true/false, 1/0, yes/no) and ``failure`` (a reason). Every problem is a named
DataError giving the file, the column and the row (1-based data row; CSV errors add the line).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from capreq.config import ExperimentConfig, TaskConfig
from capreq.errors import DataError
from capreq.space import parse_team, team_id
from capreq.trials._labels import repeated_trial
from capreq.trials._sampling import task_space

REQUIRED = ("task", "trial", "completion_s")
TEAM_COLUMNS = ("team", "team_id")
OPTIONAL = ("completed", "failure", "seed", "trace")
TRUE_WORDS = {"true", "1", "yes", "y", "t"}
FALSE_WORDS = {"false", "0", "no", "n", "f", ""}
TEXT_SUFFIXES = (".csv", ".tsv")
TABLE_SUFFIXES = (*TEXT_SUFFIXES, ".parquet", ".pq")
INT64_MAX = 2**63 - 1  # the trials table holds counts, trial numbers and seeds as int64
OUTPUT_COLUMNS = ("task", "team_id", "trial", "seed", "completion_s", "completed", "failure", "trace")


class _Where:
    """Formats 'file: row r (line l), column c' for error messages."""

    def __init__(self, path: Path) -> None:
        """Remember the file and whether it has text lines (CSV)."""
        self.path = path
        self.is_csv = path.suffix.lower() in TEXT_SUFFIXES

    def row(self, index: int, column: str | None = None) -> str:
        """Location of data row `index` (0-based) and optionally a column."""
        line = f" (line {index + 2})" if self.is_csv else ""
        col = f", column {column}" if column else ""
        return f"{self.path}: row {index + 1}{line}{col}"


def read_table(path: str | Path) -> pd.DataFrame:
    """Read a CSV/TSV or Parquet table, naming the file on any failure.

    Parameters
    ----------
    path : str or Path
        A ``.csv`` (comma-separated), ``.tsv`` or ``.parquet``/``.pq`` file. Text tables are
        read as strings, blanks kept as "".

    Returns
    -------
    DataFrame

    Raises
    ------
    DataError
        When the file is missing, cannot be parsed or has another suffix.

    Examples
    --------
    >>> import pathlib
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = pathlib.Path(tmp) / "trials.csv"
    ...     _ = path.write_text("task,trial\\nlook,0\\n")
    ...     read_table(path).to_dict("list")
    {'task': ['look'], 'trial': ['0']}
    """
    path = Path(path)
    if not path.exists():
        raise DataError(f"{path}: trial table not found")
    suffix = path.suffix.lower()
    if suffix not in TABLE_SUFFIXES:
        raise DataError(
            f"{path}: unknown table format {suffix or 'without a suffix'!r}; use .csv, .tsv or .parquet"
        )
    if path.is_dir():
        raise DataError(f"{path}: is a folder, not a trial table")
    try:
        if suffix in (".parquet", ".pq"):
            return pd.read_parquet(path)
        if suffix == ".tsv":
            return pd.read_csv(path, sep="\t", dtype=str, keep_default_na=False)
        return pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
    except UnicodeDecodeError as exc:
        raise DataError(
            f"{path}: not UTF-8 text (byte {exc.start}); a binary file, or text in another encoding "
            "such as UTF-16: save it as UTF-8"
        ) from None
    except (ValueError, OSError, pd.errors.ParserError) as exc:
        raise DataError(f"{path}: cannot read the trial table: {_one_line(exc)}") from None


def import_trials(
    path: str | Path, config: ExperimentConfig, extra_columns: Sequence[str] = ()
) -> pd.DataFrame:
    """Read, check and convert a table of real trials to the simulator's trials table (seed -1).

    The input columns are described in the module docstring (task, the team, trial,
    completion_s; optional completed, failure, seed and trace). Every team must lie in its task's
    configuration space.

    Parameters
    ----------
    path : str or Path
        A CSV, TSV or Parquet file (see `read_table`).
    config : ExperimentConfig
        The agent types (the team's columns), tasks and sampling limits.
    extra_columns : sequence of str, default ()
        Further columns to require and carry through unchanged (any other unknown column is an
        error).

    Returns
    -------
    DataFrame
        The trials table: task, team_id, one count column per agent type, trial, seed (-1 unless
        given), completion_s (NaN when not completed), completed, failure, trace, then
        `extra_columns`.

    Raises
    ------
    DataError
        Naming the file, the 1-based data row (CSV: and line) and the column: a missing or
        unknown column, an unknown task, a bad count, team, number or boolean, a team outside its
        task's space, or a (task, team, trial) seen twice.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> import pathlib
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = pathlib.Path(tmp) / "rig.csv"
    ...     _ = path.write_text("task,team,trial,completion_s\\nlook,1-0,0,41.5\\nfetch,0-2,0,\\n")
    ...     trials = import_trials(path, config)
    >>> trials[["task", "team_id", "lifter", "completion_s", "completed", "seed"]].to_dict("list")
    ... # doctest: +NORMALIZE_WHITESPACE
    {'task': ['look', 'fetch'], 'team_id': ['1-0', '0-2'], 'lifter': [0, 2],
     'completion_s': [41.5, nan], 'completed': [True, False], 'seed': [-1, -1]}
    """
    path = Path(path)
    extra_columns = _extra_columns(extra_columns, config)
    raw = read_table(path)
    where = _Where(path)
    raw.columns = [str(c).strip() for c in raw.columns]
    if raw.empty:
        raise DataError(f"{path}: the trial table has no rows")
    counts = _team_counts(raw, config, where, extra_columns)
    table = pd.DataFrame({"task": _tasks(raw, config, where)})
    types = config.agent_type_names
    table["team_id"] = [team_id(row) for row in counts]
    for k, name in enumerate(types):
        table[name] = counts[:, k]
    table["trial"] = _integers(raw["trial"], where, "trial")
    table["seed"] = _integers(raw["seed"], where, "seed", allow_negative=True) if "seed" in raw else -1
    completion, completed = _outcomes(raw, where)
    table["completion_s"] = completion
    table["completed"] = completed
    table["failure"] = (
        np.array([cell.strip() for cell in _texts(raw["failure"])], dtype=object) if "failure" in raw else ""
    )
    table["trace"] = np.array(_texts(raw["trace"]), dtype=object) if "trace" in raw else ""
    _check_spaces(table, counts, config, where)
    _check_unique(table, where)
    for name in extra_columns:
        table[name] = raw[name].to_numpy()
    ordered = ["task", "team_id", *types, *OUTPUT_COLUMNS[2:], *extra_columns]
    return table[ordered]


def _extra_columns(names: Sequence[str], config: ExperimentConfig) -> list[str]:
    """The columns to carry through, each once; one the trials table already has is refused."""
    names = list(dict.fromkeys(str(name) for name in names))
    read = (*REQUIRED, *TEAM_COLUMNS, *OPTIONAL, *OUTPUT_COLUMNS, *config.agent_type_names)
    taken = [name for name in names if name in read]
    if taken:
        raise DataError(
            f"extra column(s) {taken}: the trials table has them already (its columns are read, not "
            "carried through); keep only other columns"
        )
    return names


def _texts(column: pd.Series) -> list[str]:
    """A column's cells as strings, a missing cell (None, NaN: a Parquet null) as "" (a blank CSV cell)."""
    return ["" if pd.api.types.is_scalar(cell) and pd.isna(cell) else str(cell) for cell in column]


def _one_line(exc: Exception) -> str:
    """A reader's message in one line."""
    return " ".join(str(exc).split())


def _team_counts(
    raw: pd.DataFrame, config: ExperimentConfig, where: _Where, extra_columns: Sequence[str]
) -> np.ndarray:
    """(n, K) agent counts from the per-type columns or from a team column (they must agree)."""
    types = config.agent_type_names
    team_column = next((c for c in TEAM_COLUMNS if c in raw.columns), None)
    present = [c for c in types if c in raw.columns]
    missing = [c for c in (*REQUIRED, *extra_columns) if c not in raw.columns]
    if team_column is None and len(present) < len(types):
        missing.append(f"count column(s) {[t for t in types if t not in present]} (or a 'team' column)")
    if missing:
        raise DataError(f"{where.path}: missing column(s) {missing}")
    known = {*REQUIRED, *TEAM_COLUMNS, *OPTIONAL, *extra_columns, *types}
    unknown = [c for c in raw.columns if c not in known]
    if unknown:
        raise DataError(
            f"{where.path}: column(s) {unknown}: unknown agent type; the config defines "
            f"{types} (pass extra_columns / --keep to carry other columns through)"
        )
    if team_column is None or len(present) == len(types):  # no team column: every count column is there
        counts = np.column_stack([_integers(raw[name], where, name) for name in types])
        if team_column is not None:
            _check_team_column(raw[team_column], counts, where, team_column)
        return counts
    counts = _parse_team_column(raw[team_column], len(types), where, team_column, types)
    for name in present:  # a partial set of count columns must agree with the team column
        given = _integers(raw[name], where, name)
        bad = np.flatnonzero(given != counts[:, types.index(name)])
        if len(bad):
            raise DataError(
                f"{where.row(int(bad[0]), name)}: {given[bad[0]]} disagrees with "
                f"{team_column} {raw[team_column].iloc[bad[0]]!r}"
            )
    return counts


def _parse_team_column(
    column: pd.Series, n_types: int, where: _Where, name: str, types: list[str]
) -> np.ndarray:
    """Counts from team ids like '0-1-0-2-1' (or '0,1,0,2,1')."""
    counts = []
    for row, text in enumerate(_texts(column)):
        try:
            counts.append(parse_team(text.strip(), n_types))
        except ValueError as exc:
            raise DataError(f"{where.row(row, name)}: {exc} (order {types})") from None
    return np.array(counts, dtype=np.int64).reshape(len(column), n_types)


def _check_team_column(column: pd.Series, counts: np.ndarray, where: _Where, name: str) -> None:
    """A team column given beside the count columns must say the same."""
    for row, text in enumerate(_texts(column)):
        text = text.strip()
        if text and text.replace(",", "-") != team_id(counts[row]):
            raise DataError(
                f"{where.row(row, name)}: {text!r} disagrees with the count columns ({team_id(counts[row])})"
            )


def _tasks(raw: pd.DataFrame, config: ExperimentConfig, where: _Where) -> np.ndarray:
    """Task names, each defined by the config."""
    tasks = np.array([cell.strip() for cell in _texts(raw["task"])], dtype=object)
    for row, task in enumerate(tasks):
        if task not in config.task_names:
            raise DataError(
                f"{where.row(row, 'task')}: unknown task {task!r}; the config defines {config.task_names}"
            )
    return tasks


def _integers(column: pd.Series, where: _Where, name: str, allow_negative: bool = False) -> np.ndarray:
    """A column of integers (counts, trial numbers, seeds), exact, naming the first bad cell."""
    kind = "an integer" if allow_negative else "a non-negative integer"
    values = np.empty(len(column), dtype=np.int64)
    for row, cell in enumerate(column.to_numpy()):
        value = _integer(cell)
        if value is None or (value < 0 and not allow_negative):
            raise DataError(f"{where.row(row, name)}: expected {kind}, got {cell!r}")
        if not -INT64_MAX <= value <= INT64_MAX:
            raise DataError(f"{where.row(row, name)}: {cell!r} is out of range (at most {INT64_MAX:.3g})")
        values[row] = value
    return values


def _integer(cell: object) -> int | None:
    """An int from a cell ('3', 3, 3.0), None for anything else (bools, blanks, 2.5, 'x')."""
    if isinstance(cell, (bool, np.bool_)):
        return None
    if isinstance(cell, (int, np.integer)):
        return int(cell)
    if isinstance(cell, (float, np.floating)):
        return int(cell) if math.isfinite(cell) and cell == int(cell) else None
    text = str(cell).strip()
    try:
        return int(text)
    except ValueError:
        try:
            number = float(text)
        except ValueError:
            return None
        return int(number) if math.isfinite(number) and number == int(number) else None


def _outcomes(raw: pd.DataFrame, where: _Where) -> tuple[np.ndarray, np.ndarray]:
    """completion_s (NaN when not completed) and completed, each checked."""
    text = raw["completion_s"]
    blank = pd.Series([cell.strip() in ("", "nan", "NaN", "NA") for cell in _texts(text)], index=text.index)
    times = pd.to_numeric(text.where(~blank), errors="coerce").to_numpy(dtype=float)
    for row in np.flatnonzero(~blank.to_numpy() & ~np.isfinite(times)):
        raise DataError(f"{where.row(int(row), 'completion_s')}: not a number: {text.iloc[row]!r}")
    for row in np.flatnonzero(times < 0):
        raise DataError(f"{where.row(int(row), 'completion_s')}: negative time {times[row]}")
    if "completed" in raw:
        completed = np.array([_boolean(v, where, row) for row, v in enumerate(raw["completed"])])
    else:
        completed = np.isfinite(times)
    for row in np.flatnonzero(completed & ~np.isfinite(times)):
        raise DataError(
            f"{where.row(int(row), 'completion_s')}: the trial is marked completed but has no completion time"
        )
    # The trials table's convention: a trial that did not complete has no completion time. A time
    # beside completed=false is refused rather than dropped: it may be a typo in either column.
    for row in np.flatnonzero(~completed & np.isfinite(times)):
        raise DataError(
            f"{where.row(int(row), 'completion_s')}: {times[row]:g} s, but the trial is marked not "
            "completed; leave completion_s empty for a trial that did not finish (put the reason in "
            "failure), or mark it completed"
        )
    return times, completed


def _boolean(value: object, where: _Where, row: int) -> bool:
    """Parse one 'completed' cell."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, float, np.integer, np.floating)) and value in (0, 1):
        return bool(value)
    word = str(value).strip().lower()
    if word in TRUE_WORDS:
        return True
    if word in FALSE_WORDS:
        return False
    raise DataError(f"{where.row(row, 'completed')}: expected true/false, got {value!r}")


def _check_spaces(table: pd.DataFrame, counts: np.ndarray, config: ExperimentConfig, where: _Where) -> None:
    """Every team lies in its task's configuration space; the error says which rule it breaks."""
    types = config.agent_type_names
    for task_name in config.task_names:
        rows = np.flatnonzero(table["task"].to_numpy() == task_name)
        if not len(rows):
            continue
        task = config.task(task_name)
        inside = task_space(config, task).contains(counts[rows])
        if inside.all():
            continue
        row = int(rows[np.flatnonzero(~inside)[0]])
        reason = _space_reason(counts[row], task, config)
        named = {t: int(n) for t, n in zip(types, counts[row], strict=True) if n}
        raise DataError(
            f"{where.row(row)}: team {team_id(counts[row])} {named} is not allowed at "
            f"task {task_name!r}: {reason}"
        )


def _space_reason(team: np.ndarray, task: TaskConfig, config: ExperimentConfig) -> str:
    """Why a team lies outside a task's configuration space."""
    types = config.agent_type_names
    allowed = set(task.allowed_types or types)
    banned = [t for t, n in zip(types, team, strict=True) if n > 0 and t not in allowed]
    if banned:
        return f"agent type(s) {banned} not in its allowed_types {sorted(allowed)}"
    for group in task.required_any:
        if not any(team[types.index(name)] > 0 for name in group):
            return f"needs at least one of {group}"
    if team.sum() == 0:
        return "the team is empty"
    over = [t for t, n in zip(types, team, strict=True) if n > config.sampling.max_per_type]
    if over:
        return f"more than sampling.max_per_type = {config.sampling.max_per_type} of {over}"
    return f"{int(team.sum())} agents exceed sampling.max_team_size = {config.sampling.max_team_size}"


def _check_unique(table: pd.DataFrame, where: _Where) -> None:
    """Each (task, team, trial) once: a repeated row would count that trial twice."""
    repeat = repeated_trial(table)
    if repeat is not None:
        raise DataError(f"{where.row(repeat[0], 'trial')}: {repeat[1]}")


def append_trials(existing: pd.DataFrame, new: pd.DataFrame, source: str | Path) -> pd.DataFrame:
    """The trials imported so far with a new file's rows after them; a trial already there is an error.

    Parameters
    ----------
    existing : DataFrame
        The experiment's trials table.
    new : DataFrame
        The new file's trials (`import_trials`).
    source : str or Path
        The new file, named in errors.

    Returns
    -------
    DataFrame
        Both tables, existing rows first (nothing is written here, so nothing is lost on error).

    Raises
    ------
    DataError
        Naming the new file's row (and CSV line) whose (task, team, trial) was imported before.

    Examples
    --------
    >>> import pandas as pd
    >>> old = pd.DataFrame({"task": ["look"], "team_id": ["1-0"], "trial": [0]})
    >>> append_trials(old, old.assign(trial=1), "more.csv")["trial"].tolist()
    [0, 1]
    >>> append_trials(old, old, "more.csv")
    Traceback (most recent call last):
    ...
    capreq.errors.DataError: more.csv: row 1 (line 2): trial 0 of team 1-0 at task 'look' was imported before
    """
    before = existing.set_index(["task", "team_id", "trial"]).index
    seen = new.set_index(["task", "team_id", "trial"]).index.isin(before)
    if seen.any():
        row = int(np.flatnonzero(seen)[0])
        raise DataError(
            f"{source}: row {row + 1} (line {row + 2}): trial {new['trial'].iloc[row]} of team "
            f"{new['team_id'].iloc[row]} at task {new['task'].iloc[row]!r} was imported before"
        )
    return pd.concat([existing, new], ignore_index=True)
