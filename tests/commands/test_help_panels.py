"""`capreq --help` groups every command into a panel, the panels in the order a newcomer meets them."""

from __future__ import annotations

from typer.testing import CliRunner

from capreq.commands import PANEL_OF, PANELS
from flows.app import app


def test_every_command_has_a_panel() -> None:
    names = [info.name for info in app.registered_commands] + [info.name for info in app.registered_groups]
    assert sorted(n for n in names if n not in PANEL_OF) == []
    assert sorted(PANEL_OF) == sorted(names)  # and no panel names a command that is gone


def test_help_lists_the_panels_in_order_with_run_first() -> None:
    shown = CliRunner().invoke(app, ["--help"], env={"COLUMNS": "120"})
    assert shown.exit_code == 0, shown.output
    places = [shown.output.index(f"─ {panel} ") for panel in PANELS]
    assert places == sorted(places)
    first = shown.output.split(f"─ {next(iter(PANELS))} ", 1)[1]
    assert first.split("│")[1].split()[0] == "run"
