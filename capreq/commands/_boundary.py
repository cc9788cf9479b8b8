"""The command line's one error boundary: a `CapreqError` from any command is one line and exit 2.

Every command of `capreq` (the library's and the Prefect ones that flows/ adds) runs inside
`CommandGroup.invoke`, so no command catches `CapreqError` itself: bad input (a config field, a
file, a task name) prints `error: <message>` on stderr, without a traceback, and exits with status
2; a command that has more to say (what was kept, how to resume) raises its own `typer.Exit`.
docs/errors.md lists the messages.
"""

from __future__ import annotations

from typing import Any

import typer
from typer.core import TyperGroup

from capreq.errors import CapreqError

BAD_INPUT = 2  # the exit status of every named error (docs/errors.md)


def report_error(exc: CapreqError) -> None:
    """Print a named error as the one red line on stderr that every command prints."""
    typer.secho(f"error: {exc}", fg=typer.colors.RED, err=True)


class CommandGroup(TyperGroup):
    """A typer group whose subcommands' `CapreqError`s become one line and exit status 2.

    Examples
    --------
    >>> from typer.testing import CliRunner
    >>> from capreq.errors import ConfigError
    >>> app = typer.Typer(cls=CommandGroup)
    >>> @app.command()
    ... def check(name: str) -> None:
    ...     raise ConfigError(f"{name}: no such field")
    >>> @app.command()
    ... def other() -> None: ...
    >>> result = CliRunner().invoke(app, ["check", "seed"])
    >>> result.exit_code, result.output.strip()
    (2, 'error: seed: no such field')
    """

    def invoke(self, ctx: Any) -> Any:  # a click Context: typer >= 0.25 vendors its own click
        """Run the chosen command (nested groups included); a named error ends it with status 2."""
        try:
            return super().invoke(ctx)
        except CapreqError as exc:
            report_error(exc)
            raise typer.Exit(BAD_INPUT) from None
