"""CLI commands of the trials area: simulate, calibrate, casestudy, import-trials and bench sim.

The library loads when a command runs (each imports it inside), so `capreq --help` stays light (no
pandas). The commands that write into an experiment folder hold its lock while they write, and the
ones that run trials stop on Ctrl-C with exit 130, keeping the finished trials
(capreq/commands/_writing.py).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from capreq.artifacts import ARTIFACTS, TRIAL_ROWS_DIR, artifact_path
from capreq.commands._options import SET_OPTION, load_with_overrides
from capreq.commands._writing import check_out, experiment_writer
from capreq.errors import DataError

if TYPE_CHECKING:  # annotations only; the command imports them when it runs
    import pandas as pd

    from capreq.config import ExperimentConfig
    from capreq.experiment import Learned

CONFIG_ARG = typer.Argument(..., metavar="CONFIG", help="Experiment config (YAML).")


@contextmanager
def _progress_bar(label: str) -> Iterator[Callable[[int, int], None]]:
    """A rich progress bar fed by (done, total) callbacks."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    with Progress(
        "[bold]{task.description}", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), transient=False
    ) as bar:
        handle = bar.add_task(label, total=None)

        def update(done: int, total: int) -> None:
            bar.update(handle, completed=done, total=total)

        yield update


def _logs(logs: bool | None) -> dict[str, Any]:
    """--logs/--no-logs as a config override (none when not given: sim.log_traces decides)."""
    return {} if logs is None else {"sim.log_traces": logs}


def simulate_command(
    config_path: Path = CONFIG_ARG,
    workers: int | None = typer.Option(None, help="Processes (default: sim.workers)."),
    logs: bool | None = typer.Option(
        None, "--logs/--no-logs", help="Write MCAP traces (default: sim.log_traces)."
    ),
    sets: list[str] = SET_OPTION,
) -> None:
    """Sample teams and run every trial into data/<experiment>/ (resumes what is already there)."""
    from capreq.experiment import sample_and_simulate

    config = load_with_overrides(config_path, sets, _logs(logs))
    exp_dir = config.experiment_dir()
    with experiment_writer(exp_dir, trials_dir=exp_dir / TRIAL_ROWS_DIR), _progress_bar("trials") as progress:
        _, trials = sample_and_simulate(config, workers=workers, progress=progress)
    summary = trials.groupby("task", sort=False).agg(
        teams=("team_id", "nunique"),
        trials=("trial", "size"),
        completed=("completed", "sum"),
        min_s=("completion_s", "min"),
        median_s=("completion_s", "median"),
        max_s=("completion_s", "max"),
    )
    typer.echo(summary.round(1).to_string())
    crashed = trials[trials["failure"].str.startswith("crash: ")]
    if len(crashed):
        typer.secho(f"{len(crashed)} trial(s) crashed, e.g. {crashed['failure'].iloc[0]}", fg="yellow")
    typer.echo(f"wrote {artifact_path(config.experiment_dir(), 'trials')}")


def calibrate_command(
    config_path: Path = CONFIG_ARG,
    workers: int | None = typer.Option(None, help="Processes (default: sim.workers)."),
    share_min: float = typer.Option(0.2, help="Preferred lowest valid share of a task's teams."),
    share_max: float = typer.Option(0.9, help="Preferred highest valid share of a task's teams."),
    target_error: float = typer.Option(0.05, help="Error rate a threshold should keep the model within."),
    sets: list[str] = SET_OPTION,
) -> None:
    """Run every team of every task and print the per-task thresholds to put in the config."""
    from capreq.experiment import calibrate
    from capreq.io import write_json

    config = load_with_overrides(config_path, sets)
    out_dir = config.experiment_dir() / "calibration"
    with experiment_writer(config.experiment_dir(), trials_dir=out_dir / TRIAL_ROWS_DIR):
        with _progress_bar("calibration trials") as progress:
            result = calibrate(
                config,
                out_dir,
                workers=workers,
                share_range=(share_min, share_max),
                target_error=target_error,
                progress=progress,
            )
        write_json(
            {
                "thresholds": result.thresholds,
                "table": result.table.to_dict(orient="records"),
                "share_range": [share_min, share_max],
                "target_error": target_error,
            },
            out_dir / "calibration.json",
        )
    typer.echo(result.table.round(3).to_string(index=False))
    typer.echo("\nsuggested thresholds (tasks[*].threshold_s):")
    for task, value in result.thresholds.items():
        typer.echo(f"  {task}: {value:g}")
    typer.echo(
        f"wrote {out_dir / 'calibration.json'} (trials kept in {out_dir}/trials.d; a rerun reuses them)"
    )


def casestudy_command(
    config_path: Path = CONFIG_ARG,
    workers: int | None = typer.Option(None, help="Processes (default: sim.workers)."),
    logs: bool | None = typer.Option(None, "--logs/--no-logs", help="Write MCAP traces."),
    sets: list[str] = SET_OPTION,
) -> None:
    """Sample -> simulate -> label -> learn without Prefect; print the label table, A and b."""
    from capreq.experiment import matrix_tables, run_case_study

    config = load_with_overrides(config_path, sets, _logs(logs))
    exp_dir = config.experiment_dir()
    with experiment_writer(exp_dir, trials_dir=exp_dir / TRIAL_ROWS_DIR), _progress_bar("trials") as progress:
        study = run_case_study(config, workers=workers, progress=progress)
    a_table, b_table = matrix_tables(study.model)
    scale_a = a_table.where(a_table > 0).min().replace(0, 1)  # the paper prints A in units of its smallest
    typer.echo("Task statistics and model error (paper Table III):")
    typer.echo(study.label_table.round(3).to_string(index=False))
    typer.echo("\nLearned capabilities A^T (rows sum to 1 per capability; paper Table IV):")
    typer.echo(a_table.round(3).to_string())
    typer.echo("\nThe same, each capability in units of its smallest non-zero value:")
    typer.echo((a_table / scale_a).round(2).to_string())
    typer.echo("\nLearned requirements b^T (paper Table V):")
    typer.echo(b_table.round(3).to_string())
    findings = ", ".join(f"{k}: {'yes' if v else 'NO'}" for k, v in study.story.items())
    typer.echo(f"\nPaper's findings hold: {findings}")
    typer.echo(f"wrote {config.experiment_dir()}")


def bench_sim_command(
    config_path: Path = typer.Argument(Path("configs/paper_case_study.yaml"), metavar="CONFIG"),
    n_trials: int = typer.Option(60, help="Trials timed in-process (with and without logs)."),
    workers: int | None = typer.Option(None, help="Processes for the sweep (default: sim.workers)."),
    sweep: bool = typer.Option(True, help="Also time the whole case-study sweep."),
    out: Path = typer.Option(Path("data/bench/sim.json"), help="JSON output."),
    sets: list[str] = SET_OPTION,
) -> None:
    """Trials/s with and without MCAP logs, bytes per trial, and the case-study sweep wall time."""
    from capreq.bench.sim import format_table, run_bench

    config = load_with_overrides(config_path, sets)
    result = run_bench(config, n_trials=n_trials, workers=workers, sweep=sweep, out=out)
    typer.echo(format_table(result))
    typer.echo(f"wrote {out}")


def import_trials_command(
    file: Path = typer.Argument(..., help="CSV/TSV or Parquet table of real trials."),
    config_path: Path = CONFIG_ARG,
    out: Path | None = typer.Option(
        None, help="Output, a .parquet file (default data/<experiment>/trials.parquet)."
    ),
    keep: list[str] = typer.Option([], "--keep", help="Extra input column to carry (repeatable)."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing trials table."),
    append: bool = typer.Option(
        False,
        "--append",
        help="Add the rows to the existing trials table (a trial already there is an error).",
    ),
    learn: bool = typer.Option(
        False,
        "--learn",
        help="Then label and learn: write labels, model and label table beside the trials and print A and b.",
    ),
    sets: list[str] = SET_OPTION,
) -> None:
    """Import real trial results as the experiment's trials table (optionally label and learn).

    Everything is checked, and with --learn labelled and learned, before the first file is written:
    a refusal leaves the experiment folder as it was.
    """
    from capreq.experiment import learn_from_trials, write_learned
    from capreq.io import write_parquet
    from capreq.pipeline import record_provenance
    from capreq.trials import import_trials, record_trials_source

    config = load_with_overrides(config_path, sets)
    target = out or artifact_path(config.experiment_dir(), "trials")
    others = tuple(name for key, name in ARTIFACTS.items() if key != "trials")
    check_out(target, (".parquet",), "a Parquet trials table", not_named=others)
    table = import_trials(file, config, extra_columns=keep)
    in_experiment = target.name == ARTIFACTS["trials"]  # a folder whose runs keep these, never simulate
    with experiment_writer(config.experiment_dir(), target=target):
        table, origins = _with_existing(table, target, file, append=append, force=force)
        learned = learn_from_trials(table, config) if learn else None  # refuses before anything is written
        write_parquet(table, target)
        if in_experiment:
            record_trials_source(target.parent, "imported", config=config, input_file=file, origins=origins)
            record_provenance(target.parent, "simulate", by="capreq import-trials", inputs={})
        summary = table.groupby("task", sort=False).agg(
            teams=("team_id", "nunique"), trials=("trial", "size"), completed=("completed", "sum")
        )
        typer.echo(summary.to_string())
        typer.echo(f"wrote {len(table)} trials to {target}")
        if learned is not None:
            write_learned(learned, target.parent, by="capreq import-trials --learn")
            _print_learned(learned, config, target.parent)
        elif in_experiment:
            _say_if_stale(target.parent, config_path)


def _with_existing(
    table: pd.DataFrame, target: Path, file: Path, *, append: bool, force: bool
) -> tuple[pd.DataFrame, list[dict[str, Any]] | None]:
    """The table to write over `target` and, after --append, its origins; refused without a flag."""
    from capreq.io import read_parquet
    from capreq.trials import append_trials, read_trials_source, trials_origins

    if not target.exists():
        return table, None
    if append:
        before = read_parquet(target)
        previous = read_trials_source(target.parent) if target.name == ARTIFACTS["trials"] else None
        combined = append_trials(before, table, file)
        return combined, trials_origins(previous, len(before), file, len(table))
    if not force:
        raise DataError(f"{target}: already exists (pass --append to add to it, --force to replace it)")
    return table, None


def _say_if_stale(exp_dir: Path, config_path: Path) -> None:
    """After an import without --learn: say that the model learned from the earlier trials is stale."""
    from capreq.pipeline import stale_message, stale_stages

    stale = stale_stages(exp_dir, ["model"])
    if stale:
        line = stale_message(exp_dir, ["model"], stale, str(config_path))
        typer.secho(f"note: {line}", fg=typer.colors.YELLOW)


def _print_learned(learned: Learned, config: ExperimentConfig, exp_dir: Path) -> None:
    """The label table, A and b of imported trials, and what was written."""
    import pandas as pd

    labels, model, report = learned.labels, learned.model, learned.report
    typer.echo(
        f"\nlabels: {int(labels['valid'].sum())} of {len(labels)} teams valid "
        f"({config.labeling.rule}, P >= {config.labeling.min_probability})"
    )
    typer.echo(learned.label_table.round(3).to_string(index=False))
    typer.echo("\nA (capability x agent type)")
    typer.echo(
        pd.DataFrame(model.A, index=model.capabilities, columns=model.agent_types).round(3).to_string()
    )
    typer.echo("\nb (capability x task)")
    typer.echo(pd.DataFrame(model.b, index=model.capabilities, columns=model.tasks).round(3).to_string())
    typer.echo(
        f"\nwrote labels, model.json, learn_report.json, label_table.parquet and bootstrap.json to {exp_dir} "
        f"(fit {report['fit_seconds']:.3f} s, backend {report['backend']})"
    )


# What this area adds to the command line (capreq.commands.register reads these tables).
COMMANDS: dict[str, Callable[..., None]] = {
    "simulate": simulate_command,
    "calibrate": calibrate_command,
    "casestudy": casestudy_command,
    "import-trials": import_trials_command,
}
BENCH_COMMANDS: dict[str, Callable[..., None]] = {
    "sim": bench_sim_command,
}
