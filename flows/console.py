"""What `capreq run` shows: a live rich progress bar while the pipeline runs, a one-screen summary after."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from rich.columns import Columns
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    SpinnerColumn,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table
from rich.text import Text

from capreq.config import ExperimentConfig, absolute_data_dir, load_config, parse_assignments
from capreq.io import read_json, read_parquet
from capreq.pipeline import (
    STAGES,
    StagePlan,
    StopOnSignal,
    artifact_path,
    experiment_lock,
    fmt_number,
    interrupted,
    plan_run,
)
from capreq.sim import check_simulation
from flows.local_server import LocalServer

STATUS_STYLE = {
    "ran": "green",
    "cached": "cyan",
    "skipped": "dim",
    "failed": "bold red",
    "interrupted": "bold yellow",
}


class StageProgress:
    """A rich display: one line for the pipeline (which stage runs), one bar per stage that counts items."""

    def __init__(self, n_stages: int, enabled: bool = True, console: Console | None = None) -> None:
        """Prepare the display; nothing shows until it is entered."""
        self.enabled = enabled
        self.progress = Progress(
            SpinnerColumn(),
            TextColumn("{task.description:<22}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TextColumn("eta"),
            TimeRemainingColumn(),
            console=console,
            transient=False,
        )
        self.n_stages = n_stages
        self.pipeline: TaskID | None = None
        self.bars: dict[str, TaskID] = {}
        self.seen: list[str] = []

    def __enter__(self) -> StageProgress:
        """Start the live display."""
        if self.enabled:
            self.progress.start()
            self.pipeline = self.progress.add_task("pipeline", total=self.n_stages)
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        """Stop the live display, leaving the final bars on screen."""
        if self.enabled:
            if self.pipeline is not None:
                done = exc_type is None
                self.progress.update(
                    self.pipeline,
                    description="pipeline " + ("done" if done else "stopped"),
                    completed=len(self.seen) if done else len(self.seen) - 1,
                )
            self.progress.stop()

    def update(self, stage: str, done: int, total: int) -> None:
        """Progress hook: a new stage name moves the pipeline line on; totals draw that stage's bar."""
        if not self.enabled:
            return
        if stage not in self.seen:
            self.seen.append(stage)
            if self.pipeline is not None:
                self.progress.update(
                    self.pipeline, description=f"stage {stage}", completed=len(self.seen) - 1
                )
        if total > 0:
            if stage not in self.bars:
                self.bars[stage] = self.progress.add_task(f"{stage} (trials)", total=total)
            self.progress.update(self.bars[stage], total=total, completed=done)


def run_with_progress(
    config_path: Path,
    from_stage: str | None,
    only: str | None,
    set_pairs: list[str],
    show_progress: bool = True,
    verbose: bool = False,
) -> dict[str, Any]:
    """Validate the config and stage names, run the pipeline flow with a live display; the run summary.

    A second run on the same experiment fails here (ExperimentBusyError, before Prefect starts). Ctrl-C
    stops the workers and the server; the summary then says where the run stopped (`interrupted`).
    """
    overrides = parse_assignments(set_pairs)
    config = absolute_data_dir(load_config(config_path, overrides), Path.cwd())
    plans = plan_run(config, from_stage, only)  # bad stage names fail before Prefect starts
    check_simulation(config, exp_dir=config.experiment_dir())  # so does what the config shows (rc 2)
    run = {"from_stage": from_stage, "only": only, "overrides": overrides, "verbose": verbose}
    # The server starts now (the imports in _run overlap its start-up); it is stopped first on exit.
    with experiment_lock(config.experiment_dir()), StopOnSignal(), LocalServer() as server:
        return _run(config, config_path, plans, server, run, show_progress)


def _run(
    config: ExperimentConfig,
    config_path: Path,
    plans: list[StagePlan],
    server: LocalServer,
    run: dict[str, Any],
    show_progress: bool,
) -> dict[str, Any]:
    """Import Prefect and the flows, wait for the server, run the pipeline; the run summary."""
    from flows.common import SUMMARY_FILE
    from flows.logs import quiet_console
    from flows.pipeline import capreq_pipeline
    from tasks.common import add_progress_hook, remove_progress_hook

    quiet_console(not run["verbose"])  # the summary says what failed; the traceback is in the run log
    server.wait_ready()
    summary_path = config.experiment_dir() / SUMMARY_FILE
    summary_path.unlink(missing_ok=True)  # never show a previous run's summary for this one
    n_active = sum(p.action != "skip" for p in plans)
    display = StageProgress(n_active, enabled=show_progress and os.environ.get("TERM") != "dumb")
    add_progress_hook(display.update)
    error: BaseException | None = None
    try:
        with display:
            capreq_pipeline(
                config, from_stage=run["from_stage"], only=run["only"], overrides=run["overrides"] or None
            )
    except (Exception, KeyboardInterrupt) as exc:  # the summary names the stage; the error follows it
        error = exc
    finally:
        remove_progress_hook(display.update)
    if not summary_path.exists():
        raise error if error else RuntimeError("the pipeline wrote no run summary")
    summary = read_json(summary_path)
    summary["experiment_dir"] = str(config.experiment_dir())
    summary["config_path"] = str(config_path)
    # `capreq view -c CONFIG` finds this run's artifacts only if --set did not move them
    as_configured = absolute_data_dir(load_config(config_path), Path.cwd()).experiment_dir()
    summary["views_find_it"] = as_configured == config.experiment_dir()
    if isinstance(error, KeyboardInterrupt) or (error is not None and interrupted()):
        summary["interrupted"] = True
        summary["error"] = _stopped_where(summary, config.experiment_dir())
    elif error is not None:
        summary["error"] = f"{type(error).__name__}: {error}"
    return summary


def _stopped_where(summary: dict[str, Any], exp_dir: Path) -> str:
    """The interrupted line: which stage, how many trials are kept, how to resume."""
    stage = next((r["stage"] for r in summary["stages"] if r["status"] == "interrupted"), "start-up")
    kept = sum(1 for _ in (exp_dir / "trials.d").rglob("*.json")) if (exp_dir / "trials.d").is_dir() else 0
    return (
        f"interrupted during {stage}: earlier stages and {kept} finished trials are kept in "
        f"{_short(str(exp_dir))}/; run the same command to resume"
    )


def print_summary(summary: dict[str, Any], console: Console | None = None) -> None:
    """One screen: per stage its status (ran / cached / skipped / failed), wall time and artifact."""
    console = console or Console()
    table = Table(title=f"capreq run: {summary.get('experiment', '')}", title_justify="left")
    for column, justify in (
        ("stage", "left"),
        ("status", "left"),
        ("time", "right"),
        ("artifact", "left"),
        ("note", "left"),
    ):
        table.add_column(column, justify=justify)  # type: ignore[arg-type]
    rows = sorted(summary["stages"], key=lambda r: STAGES.index(r["stage"]) if r["stage"] in STAGES else 99)
    if not rows:
        console.print("no stage ran")
    for row in rows:
        style = STATUS_STYLE.get(row["status"], "")
        seconds = f"{row['seconds']:.1f} s" if row["status"] in ("ran", "cached", "failed") else ""
        artifact = Path(row["artifact"]).name if row["artifact"] else ""
        table.add_row(
            row["stage"],
            Text(row["status"], style=style),
            seconds,
            Text(artifact),
            Text(_clip(row.get("note", ""), 48)),  # Text: brackets in a note are not markup
        )
    console.print(table)
    console.print(
        f"total {summary.get('total_s', 0.0):.1f} s in the flow; artifacts in "
        f"{_short(summary.get('experiment_dir', ''))}/ ; Prefect runs in "
        f"{_short(os.environ.get('PREFECT_HOME', '~/.prefect'))}/",
        markup=False,
        highlight=False,
    )
    if summary.get("runner"):
        console.print(f"runner: {summary['runner']}", markup=False, highlight=False)
    if "error" in summary:
        label = "stopped: " if summary.get("interrupted") else "error: "
        console.print(
            Text.assemble(
                (label, "bold yellow" if summary.get("interrupted") else "bold red"), summary["error"]
            )
        )
        if summary.get("log") and not summary.get("interrupted"):
            console.print(
                f"the traceback and the run's log: {_short(summary['log'])} (or run again with --verbose)",
                markup=False,
                highlight=False,
            )
    elif summary.get("experiment_dir"):
        done = {r["stage"] for r in summary["stages"] if r["status"] in ("ran", "cached")}
        print_results(Path(summary["experiment_dir"]), console, done)
        print_where_to_look(summary, console)


def print_where_to_look(summary: dict[str, Any], console: Console) -> None:
    """The closing lines: the report figures, the rerun recordings, the Prefect UI on these runs."""
    exp_dir = Path(summary["experiment_dir"])
    config = summary.get("config_path") or "CONFIG"
    lines = ["where to look:"]
    figures = sorted(p.name for p in artifact_path(exp_dir, "report").glob("*.png"))
    if figures:
        lines.append(f"  figures     {_short(str(artifact_path(exp_dir, 'report')))}/ ({', '.join(figures)})")
    recordings = artifact_path(exp_dir, "recordings")
    rrd = sorted(p.name for p in recordings.glob("*.rrd"))
    if rrd:
        lines.append(f"  recordings  {_short(str(recordings))}/ ({', '.join(rrd)}; `rerun FILE` opens one)")
    if summary.get("views_find_it", True):  # after --set data_dir=..., `-c CONFIG` would look elsewhere
        if "plan.rrd" in rrd:
            lines.append(
                f"  the plan    capreq view plan -c {config} --web   (rerun's web viewer, 127.0.0.1)"
            )
        if "model.rrd" in rrd:
            lines.append(f"  the model   capreq view model -c {config} --web")
        if "trials.rrd" in rrd:
            lines.append(f"  a trial     capreq view trial -c {config} TASK   (lists the teams with traces)")
    lines.append("  past runs   capreq runs " + str(config))
    lines.append("  Prefect UI  capreq ui   (this project's runs, offline, http://127.0.0.1:4200)")
    console.print("\n".join(lines), highlight=False, markup=False)


def print_results(exp_dir: Path, console: Console, stages: set[str]) -> None:
    """The learned A and b side by side, and the plan's outcome, for the stages this run went through."""
    caps, reqs = artifact_path(exp_dir, "capabilities"), artifact_path(exp_dir, "requirements")
    if "learn" in stages and caps.exists() and reqs.exists():
        console.print("learned A (capability x agent type) and b (capability x task):")
        console.print(
            Columns(
                [_matrix(read_parquet(caps), "agent_type", "A"), _matrix(read_parquet(reqs), "task", "b")]
            )
        )
    report = artifact_path(exp_dir, "allocation_report")
    if "allocate" in stages and report.exists():
        plan = read_json(report)
        line = (
            f"plan: {plan.get('status')}, objective {fmt_number(plan.get('objective'))}, planned makespan "
            f"{fmt_number(plan.get('makespan'))} s, {len(plan.get('routes', []))} agents"
        )
        executed = artifact_path(exp_dir, "execution_report")
        if "execute" in stages and executed.exists():
            run = read_json(executed)
            line += (
                f"; executed: mission {fmt_number(run.get('mission_s', 0))} s, "
                f"{run.get('n_met')}/{run.get('n_tasks')} thresholds met"
            )
        console.print(line, markup=False)


def _matrix(long: Any, columns: str, title: str) -> Table:
    """A long (capability, name, value) table as a small rich matrix."""
    wide = long.pivot_table(index="capability", columns=columns, values="value", aggfunc="first", sort=False)
    table = Table(title=title, title_justify="left")
    table.add_column("")
    for name in wide.columns:
        table.add_column(str(name), justify="right")
    for cap, row in wide.iterrows():
        table.add_row(str(cap), *("" if v != v else f"{v:.2f}" for v in row))
    return table


def _clip(text: str, width: int) -> str:
    """The text cut to `width` characters (the full error is printed under the table)."""
    return text if len(text) <= width else text[: width - 1] + "…"


def _short(path: str) -> str:
    """A path relative to the working directory when it lies below it."""
    if not path:
        return ""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return path


def print_history(config_path: Path, set_pairs: list[str], console: Console | None = None) -> None:
    """`capreq runs`: one row per kept run summary of the experiment, oldest first."""
    from capreq.pipeline import history_rows, read_history

    config = absolute_data_dir(load_config(config_path, parse_assignments(set_pairs)), Path.cwd())
    console = console or Console()
    rows = history_rows(read_history(config.experiment_dir()))
    if not rows:
        console.print(f"no runs kept in {_short(str(config.experiment_dir()))}/runs/ yet", markup=False)
        return
    table = Table(title=f"runs of {config.experiment} ({_short(str(config.experiment_dir()))}/runs/)")
    for column in rows[0]:
        table.add_column(column, justify="right" if column in NUMERIC_COLUMNS else "left")
    for row in rows:
        table.add_row(*(Text(value) for value in row.values()))
    console.print(table)


NUMERIC_COLUMNS = ("time", "error", "objective", "makespan", "mission", "met")
