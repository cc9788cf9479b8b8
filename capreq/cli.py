"""The `capreq` command line (typer); each area registers its commands from capreq.commands."""

from __future__ import annotations

import os
from importlib import import_module

import typer

app = typer.Typer(help="Learn agent capabilities and task requirements from trials; plan with them.",
                  no_args_is_help=True, add_completion=False)
bench_app = typer.Typer(help="Benchmarks: print a table and write their numbers.",
                        no_args_is_help=True)
app.add_typer(bench_app, name="bench")

# One module per area; each defines register(app, bench_app). The Prefect commands (run, serve,
# bench pipeline) are added by flows/cli.py, the console script, so the library never imports Prefect.
COMMAND_MODULES = ("learning", "trials", "allocation", "viewing")


def _offline_defaults() -> None:
    """Keep Prefect, rerun and matplotlib local and quiet unless the user set otherwise."""
    os.environ.setdefault("DO_NOT_TRACK", "1")
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "120")
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    os.environ.setdefault("MPLBACKEND", "Agg")


for _name in COMMAND_MODULES:
    import_module(f"capreq.commands.{_name}").register(app, bench_app)


def main() -> None:
    """Entry point of the `capreq` script."""
    _offline_defaults()
    app()


if __name__ == "__main__":
    main()
