"""The `capreq` command line (typer): the library's commands, registered from capreq.commands."""

from __future__ import annotations

import typer

from capreq.commands import PANEL_OF, CommandGroup, register
from capreq.environment import offline_environment

app = typer.Typer(
    cls=CommandGroup,  # the one error boundary: a CapreqError is one line and exit 2
    help="Learn agent capabilities and task requirements from trials; plan with them.",
    no_args_is_help=True,
    add_completion=False,
)
bench_app = typer.Typer(
    cls=CommandGroup, help="Benchmarks: print a table and write their numbers.", no_args_is_help=True
)
app.add_typer(bench_app, name="bench", rich_help_panel=PANEL_OF["bench"])
register(app, bench_app)


def main() -> None:
    """Entry point of `python -m capreq.cli` (the installed `capreq` script adds the Prefect commands)."""
    offline_environment()
    app()


if __name__ == "__main__":
    main()
