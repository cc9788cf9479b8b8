"""The run history: `capreq runs` lists an experiment's past pipeline runs (runs/<stamp>.json).

The runs are made by `capreq run` and the deployments (Prefect, flows/); reading them back needs no
Prefect, so the command is the library's.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import typer

from capreq.commands._options import SET_OPTION, load_with_overrides
from capreq.config import absolute_data_dir

NUMERIC_COLUMNS = ("time", "error", "objective", "makespan", "mission", "met")


def runs_command(
    config: Path = typer.Argument(..., help="Experiment config (YAML) whose past runs to list."),
    set_: list[str] = SET_OPTION,
) -> None:
    """List an experiment's past runs: flags and --set overrides beside their headline numbers."""
    # The library is imported here, not at the top: building the command line must load no pandas.
    from rich.console import Console
    from rich.table import Table
    from rich.text import Text

    from capreq.artifacts import RUNS_DIR
    from capreq.pipeline import history_rows, read_history

    experiment = absolute_data_dir(load_with_overrides(config, set_), Path.cwd())
    exp_dir = experiment.experiment_dir()
    folder = f"{_short(exp_dir)}/{RUNS_DIR}/"
    console = Console()
    rows = history_rows(read_history(exp_dir))
    if not rows:
        console.print(f"no runs kept in {folder} yet", markup=False)
        return
    table = Table(title=f"runs of {experiment.experiment} ({folder})")
    for column in rows[0]:
        table.add_column(column, justify="right" if column in NUMERIC_COLUMNS else "left")
    for row in rows:
        table.add_row(*(Text(value) for value in row.values()))
    console.print(table)


def _short(path: Path) -> str:
    """A path relative to the working directory when it lies below it."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


COMMANDS: dict[str, Callable[..., None]] = {"runs": runs_command}
