"""The run history: `capreq runs` lists an experiment's past pipeline runs (runs/<stamp>.json).

The runs are made by `capreq run` and the deployments (Prefect, flows/); reading them back needs no
Prefect, so the command is the library's. A kept run of the wrong shape is named (file and field)
rather than listed wrongly; the table fits an 80-column terminal (empty columns left out, long
cells wrapped, never cut).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from numbers import Real
from pathlib import Path
from typing import Any

import typer

from capreq.commands._options import SET_OPTION, load_with_overrides
from capreq.config import absolute_data_dir
from capreq.errors import DataError

NUMERIC_COLUMNS = ("time", "error", "objective", "makespan", "mission", "met")
WRAPPED_COLUMNS = ("settings", "ran")  # free text: folded onto more lines on a narrow terminal
MAPPINGS = ("overrides", "headline")  # the fields of a kept run that must be objects, if present
HEADLINE_NUMBERS = ("training_error", "objective", "makespan_s", "mission_s")


def runs_command(
    config: Path = typer.Argument(..., help="Experiment config (YAML) whose past runs to list."),
    set_: list[str] = SET_OPTION,
) -> None:
    """List an experiment's past runs: flags and --set overrides beside their headline numbers."""
    # The library is imported here, not at the top: building the command line must load no pandas.
    from rich import box
    from rich.console import Console
    from rich.table import Table
    from rich.text import Text

    from capreq.artifacts import RUNS_DIR
    from capreq.pipeline import history_rows

    experiment = absolute_data_dir(load_with_overrides(config, set_), Path.cwd())
    exp_dir = experiment.experiment_dir()
    folder = f"{_short(exp_dir)}/{RUNS_DIR}/"
    console = Console()
    rows = history_rows(read_runs(exp_dir / RUNS_DIR))
    if not rows:
        console.print(f"no runs kept in {folder} yet", markup=False, soft_wrap=True)  # a path stays whole
        return
    columns = [c for c in rows[0] if c == "run" or any(row[c] not in ("", "-") for row in rows)]
    title = f"runs of {experiment.experiment} ({folder})"
    table = Table(title=title, box=box.SIMPLE_HEAD, pad_edge=False)
    for column in columns:
        table.add_column(column, justify="right" if column in NUMERIC_COLUMNS else "left", no_wrap=True)
    for row in rows:
        table.add_row(*(Text(row[column]) for column in columns))
    width = sum(max(len(column), *(len(row[column]) for row in rows)) + 3 for column in columns)
    if width <= console.width:  # each column's widest cell, its padding and the rule between
        console.print(table)
        return
    # too narrow for one line a run (an 80-column terminal): a few short lines a run, nothing cut
    console.print(title, markup=False, soft_wrap=True)
    for row in rows:
        console.print(_run_block(row, columns), markup=False, overflow="fold")


def _run_block(row: dict[str, str], columns: list[str]) -> str:
    """One run as lines: its name, status and time; its settings; the stages it ran; its numbers.

    Examples
    --------
    >>> row = {"run": "20261216T183012Z", "settings": "--only learn", "status": "ok", "ran": "learn",
    ...        "time": "2.0 s", "error": "5.0%", "met": "-"}
    >>> print(_run_block(row, list(row)))
    <BLANKLINE>
    20261216T183012Z  ok  2.0 s
      settings  --only learn
      ran       learn
      error 5.0%
    """
    lines = ["", f"{row['run']}  {row['status']}  {row['time']}"]
    lines += [f"  {name:<8}  {row[name]}" for name in WRAPPED_COLUMNS if name in columns and row[name]]
    numbers = [f"{name} {row[name]}" for name in NUMERIC_COLUMNS[1:] if name in columns and row[name] != "-"]
    if numbers:
        lines.append("  " + "  ".join(numbers))
    return "\n".join(lines)


def read_runs(folder: Path) -> list[dict[str, Any]]:
    """Every kept run in `folder`, oldest first, each with its file as 'path'.

    A torn file (a killed run's, not JSON) is passed over, as the pipeline's history does; a JSON
    file of another shape is refused, naming it and the field.

    Raises
    ------
    DataError
        When a run file is not an object, or a field of it has the wrong type.
    """
    runs = []
    for path in sorted(folder.glob("*.json")) if folder.is_dir() else []:
        try:
            run = json.loads(path.read_text())
        except (OSError, ValueError):
            continue  # a torn file from a killed run: the others still list
        _check_run(run, path)
        runs.append({**run, "path": str(path)})
    return sorted(runs, key=lambda r: (str(r.get("started_utc", "")), r["path"]))


def _check_run(run: Any, path: Path) -> None:
    """Refuse a run summary whose shape `capreq runs` cannot list, naming the file and field."""
    hint = "not what capreq run keeps there: move it out of the folder to list the others"
    if not isinstance(run, dict):
        raise DataError(f"{path}: a JSON {type(run).__name__}, not a run summary object; {hint}")
    for name in MAPPINGS:
        if run.get(name) is not None and not isinstance(run[name], dict):
            raise DataError(f"{path}: {name} should be an object, got {run[name]!r}; {hint}")
    stages = run.get("stages", [])
    if not isinstance(stages, list) or not all(isinstance(s, dict) and "stage" in s for s in stages):
        raise DataError(f"{path}: stages should be a list of {{stage, status}} objects; {hint}")
    head = run.get("headline") or {}
    numbers = {"total_s": run.get("total_s"), **{f"headline.{k}": head.get(k) for k in HEADLINE_NUMBERS}}
    for name, value in numbers.items():
        if value is not None and (isinstance(value, bool) or not isinstance(value, Real)):
            raise DataError(f"{path}: {name} should be a number, got {value!r}; {hint}")


def _short(path: Path) -> str:
    """A path relative to the working directory when it lies below it."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


COMMANDS: dict[str, Callable[..., None]] = {"runs": runs_command}
