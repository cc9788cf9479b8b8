"""The CLI's commands, one private module per area; `register` adds them all to a typer app.

An area is a module that ends with tables of what it adds (`COMMANDS`, `GROUPS`, `BENCH_COMMANDS`).
The commands that drive Prefect (run, ui, serve) live beside the flows (flows/commands.py) and are
added by the console script's command line, flows/app.py, the same way, so the library never imports Prefect.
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


# `capreq --help` shows the commands in these panels, in this order, as a newcomer meets them.
PANELS: dict[str, tuple[str, ...]] = {
    "Run the pipeline": ("run", "runs", "server", "ui", "serve"),
    "Trials": ("simulate", "casestudy", "calibrate", "import-trials", "propose", "labels-oc"),
    "Learn, plan and hand over": ("allocate", "execute", "evaluate", "export"),
    "Look and check": ("view", "figures", "doctor", "bench"),
}
PANEL_OF = {name: panel for panel, names in PANELS.items() for name in names}
HELP_ORDER = {name: i for i, name in enumerate(PANEL_OF)}


def register(app: typer.Typer, bench_app: typer.Typer, areas: Iterable[ModuleType] = AREAS) -> None:
    """Add each area's tables to the CLI: `COMMANDS` and `GROUPS` to `app`, `BENCH_COMMANDS` to `bench_app`.

    An area is a module with any of those three tables (name -> command function or typer group);
    flows/app.py passes flows/commands.py, the Prefect commands, the same way. Each command goes into
    its panel of `PANELS`, and the list is kept in that order whatever the order of registration.
    """
    for area in areas:
        for name, command in getattr(area, "COMMANDS", {}).items():
            app.command(name, rich_help_panel=PANEL_OF.get(name))(command)
        for name, group in getattr(area, "GROUPS", {}).items():
            app.add_typer(group, name=name, rich_help_panel=PANEL_OF.get(name))
        for name, command in getattr(area, "BENCH_COMMANDS", {}).items():
            bench_app.command(name)(command)
    last = len(HELP_ORDER)
    app.registered_commands.sort(key=lambda info: HELP_ORDER.get(info.name or "", last))
    app.registered_groups.sort(key=lambda info: HELP_ORDER.get(info.name or "", last))


__all__ = [
    "BAD_INPUT",
    "PANELS",
    "PANEL_OF",
    "SET_OPTION",
    "CommandGroup",
    "load_with_overrides",
    "register",
    "report_error",
]
