"""The `capreq` command line: the library's commands plus the Prefect pipeline's (run, serve, bench).

flows/cli.py, the console script, imports it once it has started what `capreq run` needs first.
"""

from __future__ import annotations

from capreq.cli import app, bench_app
from capreq.cli import main as _library_main
from capreq.commands import register
from flows import commands

register(app, bench_app, areas=(commands,))


def main() -> None:
    """Run the command line: the library's `main` (the offline environment first), with these commands."""
    _library_main()


__all__ = ["app", "main"]
