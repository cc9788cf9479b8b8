"""The `capreq` command line (typer); each area registers its commands from capreq.commands."""

from __future__ import annotations

from importlib import import_module

import typer

from capreq.environment import offline_environment

app = typer.Typer(
    help="Learn agent capabilities and task requirements from trials; plan with them.",
    no_args_is_help=True,
    add_completion=False,
)
bench_app = typer.Typer(help="Benchmarks: print a table and write their numbers.", no_args_is_help=True)
app.add_typer(bench_app, name="bench")

# One module per area; each defines register(app, bench_app). The Prefect commands (run, serve,
# bench pipeline) are added by flows/cli.py, the console script, so the library never imports Prefect.
COMMAND_MODULES = ("learning", "trials", "allocation", "viewing")


for _name in COMMAND_MODULES:
    import_module(f"capreq.commands.{_name}").register(app, bench_app)


def main() -> None:
    """Entry point of the `capreq` script."""
    offline_environment()
    app()


if __name__ == "__main__":
    main()
