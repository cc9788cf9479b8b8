"""`capreq run`, `capreq ui` and `capreq serve`: the Prefect pipeline from the command line.

These live beside the flows (not in capreq/) because they drive Prefect; flows/app.py adds the tables
at the end of this module to the library's CLI, as `capreq.commands.register` does for the library's
areas. A `CapreqError` raised here is reported by the CLI's one error boundary (capreq.commands).
Prefect and the flows are imported inside the command functions, after the offline environment is
set, so `capreq --help` stays fast.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path

import typer

from capreq.commands import SET_OPTION, CommandGroup
from capreq.environment import prefect_environment

# Set once `capreq run` has printed its summary: the console script may then end the process at once.
RUN_FINISHED = False


def run_command(
    config: Path = typer.Argument(..., help="Experiment config (YAML), e.g. configs/paper_case_study.yaml."),
    from_stage: str | None = typer.Option(None, "--from", help="Rerun this stage and every later one."),
    only: str | None = typer.Option(None, "--only", help="Rerun only this stage (earlier ones from cache)."),
    set_: list[str] = SET_OPTION,
    verbose: bool = typer.Option(False, "--verbose", "-v", help="Show Prefect's and Dask's INFO logs."),
    no_progress: bool = typer.Option(False, "--no-progress", help="No live progress bar."),
) -> None:
    """Run the pipeline (sample, simulate, label, learn, allocate, execute, visualize) through Prefect."""
    prefect_environment(verbose)
    from capreq.config import parse_assignments
    from capreq.pipeline import resolve_run
    from flows.console import print_summary, run_with_progress
    from flows.server_process import start_in_background

    # The run is resolved once, here: a bad config, --set or stage name fails before Prefect starts
    # (and what the simulator cannot run, before the trials: run_with_progress).
    plan = resolve_run(config, from_stage, only, parse_assignments(set_))
    # The server (if none runs) starts now, so its start-up overlaps the cache check and the imports;
    # a run with nothing to run needs it too, to be recorded.
    start_in_background()
    try:
        summary = run_with_progress(plan, show_progress=not no_progress, verbose=verbose)
    except KeyboardInterrupt:  # before any stage started (while Prefect's server was starting)
        typer.secho(
            "interrupted: finished stages and trials are kept; run the same command to resume",
            fg=typer.colors.YELLOW,
            err=True,
        )
        raise typer.Exit(130) from None
    print_summary(summary)
    global RUN_FINISHED
    RUN_FINISHED = True
    if summary.interrupted:
        raise typer.Exit(130)
    if summary.error or any(record.status == "failed" for record in summary.records):
        raise typer.Exit(1)


def ui_invocation(host: str, port: int) -> tuple[list[str], dict[str, str]]:
    """The command and environment of `capreq ui`: Prefect's server and UI on ./.prefect, offline."""
    prefect_environment()
    env = {k: v for k, v in os.environ.items() if k != "PREFECT_API_URL"}  # the UI talks to this server
    env.update(
        PREFECT_SERVER_ANALYTICS_ENABLED="false",
        DO_NOT_TRACK="1",
        PREFECT_SERVER_UI_SHOW_PROMOTIONAL_CONTENT="false",
        PREFECT_UI_ENABLED="true",
    )
    argv = [sys.executable, "-m", "prefect", "server", "start", "--host", host, "--port", str(port)]
    return argv, env


def ui_command(
    host: str = typer.Option("127.0.0.1", help="Interface to listen on (loopback by default)."),
    port: int = typer.Option(4200, help="Port of the UI and its API."),
) -> None:
    """Start the Prefect UI on this project's runs (.prefect/ here), offline; Ctrl-C stops it."""
    argv, env = ui_invocation(host, port)
    typer.echo(f"Prefect UI on {env['PREFECT_HOME']}: http://{host}:{port} (Ctrl-C stops it)")
    os.execve(argv[0], argv, env)  # the server gets the terminal and its signals directly


def serve_command(
    configs: Path = typer.Option(Path("configs"), help="Serve a pipeline deployment per YAML config here."),
    data_root: Path = typer.Option(Path("."), help="Relative data_dir in configs resolve against this."),
    limit: int | None = typer.Option(None, help="At most this many flow runs at once."),
) -> None:
    """Serve the deployments (pipeline per config, each stage, the evaluation) to a Prefect server."""
    prefect_environment()
    from flows.serve import serve_all

    serve_all(configs, data_root, limit)


server_app = typer.Typer(
    cls=CommandGroup,
    help="The project's Prefect server, which `capreq run` starts and later runs share.",
    no_args_is_help=True,
)


@server_app.command("status")
def server_status_command() -> None:
    """Say whether the project's Prefect server runs, where, and when it stops by itself."""
    prefect_environment()
    from flows.server import server_status
    from flows.server_files import prefect_home

    if os.environ.get("PREFECT_API_URL"):
        url = os.environ["PREFECT_API_URL"]
        typer.echo(f"PREFECT_API_URL is set: capreq runs use {url} and start nothing")
    status, state = server_status()
    if state is None:
        typer.echo(f"stopped (PREFECT_HOME {prefect_home()}); the next `capreq run` starts it")
        return
    typer.echo(
        f"{status}: {state.url} (pid {state.pid}, PREFECT_HOME {state.home}); "
        f"stops after {state.idle_minutes:g} min without a run"
    )


@server_app.command("start")
def server_start_command() -> None:
    """Start the project's Prefect server in the background (the first `capreq run` does it anyway)."""
    prefect_environment()
    from flows.server import ProjectServer

    with ProjectServer() as server:
        server.wait_ready()
        state = server.state
        assert state is not None
        typer.echo(f"running: {state.url} (pid {state.pid}); stops after {state.idle_minutes:g} min idle")


@server_app.command("stop")
def server_stop_command(
    timeout: float = typer.Option(60.0, help="Seconds to wait for the runs still using it."),
) -> None:
    """Stop the project's Prefect server once no run uses it (runs in progress finish first)."""
    prefect_environment()
    from flows.server_process import stop_server

    state = stop_server(timeout_s=timeout)
    if state is None:
        typer.echo("no server was running")
    else:
        typer.echo(f"stopped the server at {state.url} (pid {state.pid})")


# What the Prefect layer adds to the command line (read by capreq.commands.register).
COMMANDS: dict[str, Callable[..., None]] = {
    "run": run_command,
    "ui": ui_command,
    "serve": serve_command,
}
GROUPS: dict[str, typer.Typer] = {"server": server_app}
