"""The CLI's commands, one private module per area; `register` adds them all to a typer app.

The Prefect commands (run, serve, bench pipeline) live beside the flows (flows/commands.py) and are
added by the console script, flows/cli.py, so the library never imports Prefect. Every command runs
inside `CommandGroup`, the one error boundary (capreq/commands/_boundary.py).
"""

from __future__ import annotations

import typer

from capreq.commands import _active, _allocation, _doctor, _execute, _export, _learning, _trials, _viewing
from capreq.commands._boundary import BAD_INPUT, CommandGroup, report_error

AREAS = (_learning, _trials, _allocation, _viewing, _execute, _doctor, _active, _export)


def register(app: typer.Typer, bench_app: typer.Typer) -> None:
    """Add every area's commands to `app` and its benchmarks to `bench_app`."""
    for area in AREAS:
        area.register(app, bench_app)


__all__ = ["BAD_INPUT", "CommandGroup", "register", "report_error"]
