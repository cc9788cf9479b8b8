"""CLI commands of the viewing area: `capreq view trial|model|plan|evaluation` and `capreq figures`.

The library loads when a command runs (each imports it inside), so `capreq --help` stays light (no
pandas). A recording that cannot be written is bad input (exit 2, at the CLI's boundary); a viewer
that cannot be opened once the recording is written exits 1. Writing into an experiment folder
(views/, report/) holds its lock, as every writer does (capreq/commands/_writing.py).
"""

from __future__ import annotations

import signal
from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

from capreq.artifacts import TRACES_DIR
from capreq.commands._boundary import report_error
from capreq.commands._options import SET_OPTION, load_with_overrides
from capreq.commands._writing import ALLOW_STALE_OPTION, check_fresh, experiment_writer
from capreq.errors import DataError

DEFAULT_CONFIG = Path("configs/paper_case_study.yaml")

view_app = typer.Typer(
    help="Write rerun recordings (.rrd) of trials, the model, the plan or an "
    "evaluation; --spawn / --web open them.",
    no_args_is_help=True,
)

CONFIG_OPTION = typer.Option(DEFAULT_CONFIG, "--config", "-c", help="Experiment config (YAML).")
OUT_OPTION = typer.Option(
    None, "--out", "-o", help="Where to write the .rrd (default: data/<experiment>/views/)."
)
SPAWN_OPTION = typer.Option(False, "--spawn", help="Open the recording in the desktop viewer.")
WEB_OPTION = typer.Option(False, "--web", help="Serve the web viewer on 127.0.0.1 until Ctrl-C.")
MAX_PORT = 65535  # TCP ports are 16-bit; 0 would mean "any", which the printed address cannot name
WEB_PORT_OPTION = typer.Option(
    9090, "--web-port", min=1, max=MAX_PORT, help="HTTP port of the web viewer (127.0.0.1)."
)
GRPC_PORT_OPTION = typer.Option(
    9876, "--grpc-port", min=1, max=MAX_PORT, help="gRPC port the web viewer reads from."
)


VIEWER_FAILED = 1  # the recording is written; no display or a busy port is not bad input


def _run(
    make: Callable[[], Path],
    spawn: bool,
    web: bool,
    web_port: int,
    grpc_port: int,
    exp_dir: Path | None = None,
    out: Path | None = None,
) -> None:
    """Write a recording (under `exp_dir`'s lock unless `out` lies outside it), then open it as asked.

    The lock is held while the recording is written, not while a viewer shows it.
    """
    from capreq.viz import ViewerError, analytics_off

    analytics_off()
    if spawn and web:
        raise typer.BadParameter("choose one of --spawn and --web", param_hint="--spawn/--web")
    path = _unless_os_error(make if exp_dir is None else lambda: _locked(exp_dir, make, out))
    typer.echo(f"wrote {path}")
    try:
        _open(path, spawn, web, web_port, grpc_port)
    except ViewerError as exc:
        report_error(exc)
        raise typer.Exit(VIEWER_FAILED) from None


def _locked(exp_dir: Path, write: Callable[[], Any], target: Path | None = None) -> Any:
    """Run a writer holding the experiment's lock (`experiment_writer`), as every writer of the folder.

    A folder that does not exist holds nothing to guard (the lock would create it): the writer then
    runs as it is and names what it misses.
    """
    if not exp_dir.is_dir():
        return write()
    with experiment_writer(exp_dir, target=target):
        return write()


def _unless_os_error(write: Callable[[], Any]) -> Any:
    """Run a writer; a file it cannot read or write (OSError) is bad input like a named error."""
    try:
        return write()
    except OSError as exc:
        raise DataError(str(exc)) from exc


def _open(path: Path, spawn: bool, web: bool, web_port: int, grpc_port: int) -> None:
    """Open the desktop viewer, or serve the web viewer until interrupted, or print how to do either."""
    from capreq.viz import serve_web, spawn_viewer

    if spawn:
        spawn_viewer([path])
        typer.echo("opened the rerun viewer")
    elif web:
        viewer = serve_web([path], web_port=web_port, grpc_port=grpc_port)
        typer.echo(f"web viewer: {viewer.url}   (Ctrl-C stops it)")
        previous = signal.signal(signal.SIGTERM, _interrupt)  # `kill` stops the viewer as Ctrl-C does
        try:
            viewer.process.wait()
        except KeyboardInterrupt:
            pass
        finally:
            viewer.stop()
            signal.signal(signal.SIGTERM, previous)
    else:
        typer.echo(f"open it with: rerun {path}   (or add --spawn / --web)")


def _interrupt(signum: int, frame: Any) -> None:
    """Turn SIGTERM into KeyboardInterrupt so the web viewer we started is stopped too."""
    raise KeyboardInterrupt


@view_app.command("trial")
def view_trial(
    task: str = typer.Argument(..., help="Task name, e.g. find_and_pick."),
    team: str | None = typer.Argument(
        None,
        help="Team id: agents per type in config order, e.g. "
        "0-1-0-1-1 (leave out to list the teams with traces).",
    ),
    trial: int | None = typer.Argument(None, help="Trial number (default: every trial, side by side)."),
    config: Path = CONFIG_OPTION,
    out: Path = OUT_OPTION,
    no_mcap: bool = typer.Option(False, "--no-mcap", help="Skip rerun's native import of the MCAP."),
    spawn: bool = SPAWN_OPTION,
    web: bool = WEB_OPTION,
    web_port: int = WEB_PORT_OPTION,
    grpc_port: int = GRPC_PORT_OPTION,
    sets: list[str] = SET_OPTION,
) -> None:
    """Watch a team's trial(s) from their MCAP traces: region, blocks, robots by type, coverage, events."""
    from capreq.space import parse_team, team_id
    from capreq.viz import record_trial, views_dir

    cfg = load_with_overrides(config, sets)
    if team is None:
        _list_teams(cfg, task)
        return
    try:
        team_key = team_id(parse_team(team, len(cfg.agent_type_names)))
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="TEAM") from None
    _run(
        lambda: record_trial(cfg, task, team_key, trial, out, with_mcap=not no_mcap, folder=views_dir(cfg)),
        spawn,
        web,
        web_port,
        grpc_port,
        cfg.experiment_dir(),
        out,
    )


def _list_teams(cfg: Any, task: str) -> None:
    """Print the teams of a task that have traces (with their labels when there are some)."""
    from capreq.viz import traced_teams

    table = traced_teams(cfg, task)
    if not len(table):
        typer.echo(f"no traces for {task} under {cfg.experiment_dir() / TRACES_DIR} (run the simulate stage)")
        return
    typer.echo(f"teams of {task} with traces (agents per type: {', '.join(cfg.agent_type_names)}):")
    typer.echo(table.to_string(index=False))


@view_app.command("model")
def view_model(
    config: Path = CONFIG_OPTION,
    out: Path = OUT_OPTION,
    spawn: bool = SPAWN_OPTION,
    web: bool = WEB_OPTION,
    web_port: int = WEB_PORT_OPTION,
    grpc_port: int = GRPC_PORT_OPTION,
    sets: list[str] = SET_OPTION,
    allow_stale: bool = ALLOW_STALE_OPTION,
) -> None:
    """See the learned A and b, and which labelled teams the model accepts, per task."""
    from capreq.viz import record_model, views_dir

    cfg = load_with_overrides(config, sets)
    check_fresh(cfg.experiment_dir(), ("model",), allow_stale=allow_stale, config=config)
    write = lambda: record_model(cfg, out, folder=views_dir(cfg))  # noqa: E731
    _run(write, spawn, web, web_port, grpc_port, cfg.experiment_dir(), out)


@view_app.command("plan")
def view_plan(
    config: Path = CONFIG_OPTION,
    out: Path = OUT_OPTION,
    spawn: bool = SPAWN_OPTION,
    web: bool = WEB_OPTION,
    web_port: int = WEB_PORT_OPTION,
    grpc_port: int = GRPC_PORT_OPTION,
    sets: list[str] = SET_OPTION,
    allow_stale: bool = ALLOW_STALE_OPTION,
) -> None:
    """Follow the plan on the map: routes, agents on mission_time, execution against thresholds."""
    from capreq.viz import record_plan, views_dir

    cfg = load_with_overrides(config, sets)
    check_fresh(cfg.experiment_dir(), ("plan",), allow_stale=allow_stale, config=config)
    write = lambda: record_plan(cfg, out, folder=views_dir(cfg))  # noqa: E731
    _run(write, spawn, web, web_port, grpc_port, cfg.experiment_dir(), out)


@view_app.command("evaluation")
def view_evaluation(
    table: Path = typer.Argument(Path("data/evaluation"), help="evaluation.parquet or its folder."),
    out: Path = typer.Option(
        None,
        "--out",
        "-o",
        help="Where to write the .rrd (default: recordings/evaluation.rrd beside the table).",
    ),
    spawn: bool = SPAWN_OPTION,
    web: bool = WEB_OPTION,
    web_port: int = WEB_PORT_OPTION,
    grpc_port: int = GRPC_PORT_OPTION,
) -> None:
    """Plot prediction error and fit time per case from `capreq evaluate`'s table."""
    from capreq.viz import record_evaluation

    _run(lambda: record_evaluation(table, out), spawn, web, web_port, grpc_port)


def figures_command(
    experiment_dir: Path = typer.Argument(..., help="An experiment folder, e.g. data/paper_case_study."),
    config: Path = typer.Option(
        None,
        "--config",
        "-c",
        help="Its config (needed for the plan map; default: found by experiment name).",
    ),
    evaluation: Path = typer.Option(
        None, "--evaluation", help="An evaluation.parquet (or folder) to draw the error figure from."
    ),
    sets: list[str] = SET_OPTION,
    allow_stale: bool = ALLOW_STALE_OPTION,
) -> None:
    """Draw the paper's figures from an experiment's artifacts into <EXPERIMENT_DIR>/report/."""
    from capreq.viz import write_figures

    cfg = _figures_config(experiment_dir, config, sets)
    check_fresh(experiment_dir, ("model", "plan"), allow_stale=allow_stale, config=config or "CONFIG")
    written = _unless_os_error(
        lambda: _locked(experiment_dir, lambda: write_figures(experiment_dir, cfg, evaluation))
    )
    for name, path in written.items():
        typer.echo(f"{name}: {path}")
    if cfg is None and "plan_map" not in written:
        typer.echo("(no config given or found, so no plan map; pass --config)")


def _figures_config(experiment_dir: Path, config: Path | None, sets: list[str]) -> Any:
    """The config for an experiment folder: the one given, else configs/<name>.yaml if it exists."""
    candidate = config or Path("configs") / f"{experiment_dir.name}.yaml"
    if config is None and not candidate.exists():
        if sets:
            raise typer.BadParameter(
                f"no config to apply it to ({candidate} not found): give --config", param_hint="--set"
            )
        return None
    cfg = load_with_overrides(candidate, sets)
    # The folder given wins over the config's data_dir: figures of a copied or moved experiment work.
    return cfg.model_copy(update={"data_dir": experiment_dir.parent, "experiment": experiment_dir.name})


# What this area adds to the command line (capreq.commands.register reads these tables).
COMMANDS: dict[str, Callable[..., None]] = {
    "figures": figures_command,
}
GROUPS: dict[str, typer.Typer] = {
    "view": view_app,
}
