"""The `capreq` console script: the library's commands plus the Prefect pipeline's (run, serve, bench)."""

from __future__ import annotations

from capreq.cli import app, bench_app
from capreq.cli import main as _library_main
from flows.commands import register

register(app, bench_app)


def main() -> None:
    """Entry point of the `capreq` script."""
    _library_main()


if __name__ == "__main__":
    main()
