"""The CLI's commands, one private module per area; `register` adds them all to a typer app.

An area is a module that ends with tables of what it adds (`COMMANDS`, `GROUPS`, `BENCH_COMMANDS`).
The commands that drive Prefect (run, ui, serve) live beside the flows (flows/commands.py) and are
added by the console script, flows/cli.py, the same way, so the library never imports Prefect.
Every command runs inside `CommandGroup`, the one error boundary (capreq/commands/_boundary.py), and
every command that reads a config takes the shared `--set` (`SET_OPTION`, `load_with_overrides`).
"""

from __future__ import annotations

from collections.abc import Iterable
from types import ModuleType

import typer

from capreq.commands import (
    _active,
    _allocation,
    _doctor,
    _execute,
    _export,
    _learning,
    _pipeline_bench,
    _runs,
    _trials,
    _viewing,
)
from capreq.commands._boundary import BAD_INPUT, CommandGroup, report_error
from capreq.commands._options import SET_OPTION, load_with_overrides

AREAS: tuple[ModuleType, ...] = (
    _learning,
    _trials,
    _allocation,
    _viewing,
    _execute,
    _doctor,
    _active,
    _export,
    _runs,
    _pipeline_bench,
)


def register(app: typer.Typer, bench_app: typer.Typer, areas: Iterable[ModuleType] = AREAS) -> None:
    """Add each area's tables to the CLI: `COMMANDS` and `GROUPS` to `app`, `BENCH_COMMANDS` to `bench_app`.

    An area is a module with any of those three tables (name -> command function or typer group);
    flows/cli.py passes flows/commands.py, the Prefect commands, the same way.
    """
    for area in areas:
        for name, command in getattr(area, "COMMANDS", {}).items():
            app.command(name)(command)
        for name, group in getattr(area, "GROUPS", {}).items():
            app.add_typer(group, name=name)
        for name, command in getattr(area, "BENCH_COMMANDS", {}).items():
            bench_app.command(name)(command)


__all__ = [
    "BAD_INPUT",
    "SET_OPTION",
    "CommandGroup",
    "load_with_overrides",
    "register",
    "report_error",
]
