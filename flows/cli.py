"""The `capreq` console script: the library's commands plus the Prefect pipeline's (run, serve, bench)."""

from __future__ import annotations

from capreq.cli import app, bench_app
from capreq.cli import main as _library_main
from capreq.commands import register
from flows import commands

register(app, bench_app, areas=(commands,))


def main() -> None:
    """Entry point of the `capreq` script."""
    _library_main()


if __name__ == "__main__":
    main()
