"""The `capreq` console script: the library's commands plus the Prefect pipeline's (run, serve, bench)."""

from __future__ import annotations

import logging
import os
import sys

from capreq.cli import app, bench_app
from capreq.cli import main as _library_main
from capreq.commands import register
from flows import commands

register(app, bench_app, areas=(commands,))


def main() -> None:
    """Entry point of the `capreq` script."""
    try:
        _library_main()
    except SystemExit as done:
        if not commands.RUN_FINISHED:
            raise
        code = done.code if isinstance(done.code, int) else (0 if done.code is None else 1)
        exit_now(code)


def exit_now(code: int) -> None:
    """End a finished `capreq run` without tearing the interpreter down module by module.

    The run has printed its summary, written and closed its files and sent Prefect its last logs and
    events (flows.server.ProjectServer); what is left is the finalization of the ~2000 modules
    Prefect and the stages loaded, which takes longer than the run's own flow on a loaded machine.
    """
    logging.shutdown()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    main()
