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

from capreq.artifacts import RECORDING_FILES, TRIAL_ROWS_DIR
from capreq.io import read_json, read_parquet
from capreq.pipeline import (
    STAGES,
    RunPlan,
    RunSummary,
    StopOnSignal,
    artifact_path,
    experiment_lock,
    finished_trials,
    fmt_number,
    interrupted,
)
from flows.cached import nothing_to_run, run_from_cache
from flows.server import ProjectServer
from tasks.cache_keys import CacheCheck, check_cache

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


def run_with_progress(plan: RunPlan, show_progress: bool = True, verbose: bool = False) -> RunSummary:
    """Run a resolved run's pipeline flow under the experiment's lock, with a live display; its summary.

    A second run on the same experiment fails here (ExperimentBusyError, before Prefect starts). The
    cache records are checked first: when nothing needs to run, the answer comes without Prefect
    (flows.cached). Otherwise the project server is found or started (flows.server) while the flow's
    imports load. Ctrl-C stops the workers (never the shared server); the summary then says where the
    run stopped (`interrupted`).
    """
    with experiment_lock(plan.experiment_dir), StopOnSignal():
        checks = check_cache(plan.config, plan.experiment_dir, list(plan.stages))
        if nothing_to_run(plan, checks):
            return run_from_cache(plan, checks)
        with ProjectServer() as server:
            simulate = checks.get("simulate")
            if _may_run(plan, "simulate") and not (simulate is not None and simulate.hit):
                # The simulator (imported only when the trials may run) refuses a config it cannot run.
                from capreq.sim import check_simulation

                check_simulation(plan.config, exp_dir=plan.experiment_dir)
            return _run(plan, checks, server, show_progress, verbose)


def _may_run(plan: RunPlan, stage: str) -> bool:
    """Whether the run plans the stage at all (not skipped)."""
    return any(p.stage == stage and p.action != "skip" for p in plan.stages)


def _run(
    plan: RunPlan,
    checks: dict[str, CacheCheck],
    server: ProjectServer,
    show_progress: bool,
    verbose: bool,
) -> RunSummary:
    """Import Prefect and the flows, wait for the server, run the pipeline; the run summary."""
    from flows.logs import quiet_console
    from flows.pipeline import planned_pipeline
    from tasks.common import add_progress_hook, remove_progress_hook

    quiet_console(not verbose)  # the summary says what failed; the traceback is in the run log
    server.wait_ready()
    n_active = sum(p.action != "skip" for p in plan.stages)
    display = StageProgress(n_active, enabled=show_progress and os.environ.get("TERM") != "dumb")
    add_progress_hook(display.update)
    # The flow fills this summary as it goes, so it is here however the flow ends: a failed stage or
    # Ctrl-C leaves the flow as its exception (the flow run is Failed or Crashed in the UI) and the
    # summary already holds every stage up to the one that stopped (planned_pipeline).
    summary = plan.new_summary()
    error: BaseException | None = None
    try:
        with display:
            planned_pipeline(summary, checks)(plan)
    except (Exception, KeyboardInterrupt) as exc:  # the summary names the stage; the error follows it
        error = exc
    finally:
        remove_progress_hook(display.update)
    if error is None:
        return summary
    if not summary.stamp:  # stopped before the flow's first stage: there is no summary to show
        raise error
    if isinstance(error, KeyboardInterrupt) or interrupted():
        summary.interrupted = True
        summary.error = _stopped_where(summary)
    else:
        summary.error = f"{type(error).__name__}: {error}"
    return summary


def _stopped_where(summary: RunSummary) -> str:
    """The interrupted line: which stage, how many trials are kept, how to resume."""
    stage = next((r.stage for r in summary.records if r.status == "interrupted"), "start-up")
    exp_dir = summary.experiment_dir or Path()
    kept = finished_trials(exp_dir / TRIAL_ROWS_DIR)
    return (
        f"interrupted during {stage}: earlier stages and {kept} finished trials are kept in "
        f"{_short(str(exp_dir))}/; run the same command to resume"
    )


def print_summary(summary: RunSummary, console: Console | None = None) -> None:
    """One screen: per stage its status (ran / cached / skipped / failed), wall time and artifact."""
    console = console or Console()
    table = Table(title=f"capreq run: {summary.experiment}", title_justify="left")
    for column, justify in (
        ("stage", "left"),
        ("status", "left"),
        ("time", "right"),
        ("artifact", "left"),
        ("note", "left"),
    ):
        table.add_column(column, justify=justify)  # type: ignore[arg-type]
    rows = sorted(summary.records, key=lambda r: STAGES.index(r.stage) if r.stage in STAGES else 99)
    if not rows:
        console.print("no stage ran")
    for row in rows:
        style = STATUS_STYLE.get(row.status, "")
        seconds = f"{row.seconds:.1f} s" if row.status in ("ran", "cached", "failed") else ""
        artifact = Path(row.artifact).name if row.artifact else ""
        table.add_row(
            row.stage,
            Text(row.status, style=style),
            seconds,
            Text(artifact),
            Text(_clip(row.note, 48)),  # Text: brackets in a note are not markup
        )
    console.print(table)
    console.print(
        f"total {summary.total_s:.1f} s in the flow; artifacts in "
        f"{_short(str(summary.experiment_dir or ''))}/ ; Prefect runs in "
        f"{_short(os.environ.get('PREFECT_HOME', '~/.prefect'))}/",
        markup=False,
        highlight=False,
    )
    if summary.runner:
        console.print(f"runner: {summary.runner}", markup=False, highlight=False)
    if summary.error:
        label = "stopped: " if summary.interrupted else "error: "
        console.print(
            Text.assemble((label, "bold yellow" if summary.interrupted else "bold red"), summary.error)
        )
        if summary.log and not summary.interrupted:
            console.print(
                f"the traceback and the run's log: {_short(summary.log)} (or run again with --verbose)",
                markup=False,
                highlight=False,
            )
    elif summary.experiment_dir:
        print_results(summary.experiment_dir, console, summary.done_stages())
        print_where_to_look(summary, console)


def print_where_to_look(summary: RunSummary, console: Console) -> None:
    """The closing lines: the report figures, the rerun recordings, the Prefect UI on these runs."""
    exp_dir = summary.experiment_dir or Path()
    config = summary.config_path or "CONFIG"
    lines = ["where to look:"]
    figures = sorted(p.name for p in artifact_path(exp_dir, "report").glob("*.png"))
    if figures:
        lines.append(f"  figures     {_short(str(artifact_path(exp_dir, 'report')))}/ ({', '.join(figures)})")
    recordings = artifact_path(exp_dir, "recordings")
    rrd = sorted(p.name for p in recordings.glob("*.rrd"))
    if rrd:
        lines.append(f"  recordings  {_short(str(recordings))}/ ({', '.join(rrd)}; `rerun FILE` opens one)")
    if summary.views_find_it:  # after --set data_dir=..., `-c CONFIG` would look elsewhere
        if RECORDING_FILES["plan"] in rrd:
            lines.append(
                f"  the plan    capreq view plan -c {config} --web   (rerun's web viewer, 127.0.0.1)"
            )
        if RECORDING_FILES["model"] in rrd:
            lines.append(f"  the model   capreq view model -c {config} --web")
        if RECORDING_FILES["trials"] in rrd:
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
