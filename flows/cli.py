"""The `capreq` console script: starts the project server first when the command is `capreq run`.

The command line itself (typer, the library's commands and the pipeline's) is flows/app.py. A
`capreq run` needs the project's Prefect server, whose start-up is most of the first run of a
session, so it is started before the command line is even imported: the two load side by side.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
from pathlib import Path

from capreq.errors import CapreqError
from flows.server_files import ServerState, read_state
from flows.server_process import start_in_background

BAD_INPUT = 2  # the CLI's exit code for a bad config, stage, --set, or a busy experiment


def main() -> None:
    """Entry point of the `capreq` script."""
    started = _start_server_for(sys.argv[1:])
    # The command line after the server's start (it imports typer, rich and the commands' modules).
    from flows import commands
    from flows.app import main as command_line

    try:
        command_line()
    except SystemExit as done:
        code = done.code if isinstance(done.code, int) else (0 if done.code is None else 1)
        if started is not None and code == BAD_INPUT and not commands.RUN_FINISHED:
            _release(started)
        if not commands.RUN_FINISHED:
            raise
        exit_now(code)


def _start_server_for(args: list[str]) -> ServerState | None:
    """For `capreq run ...` (not its --help), start the project server if none runs; the one started."""
    if args[:1] != ["run"] or {"--help", "-h"} & set(args):
        return None
    try:
        return start_in_background()
    except CapreqError:  # e.g. a bad CAPREQ_SERVER_IDLE_MINUTES: the run says so, through the CLI
        return None


def _release(started: ServerState) -> None:
    """Ask the server this process started, for a run that failed on its input, to stop (unless in use)."""
    state = read_state(Path(started.home))
    if state is not None and state.pid == started.pid:
        with contextlib.suppress(ProcessLookupError):
            os.kill(started.pid, signal.SIGTERM)  # it stops once no run holds the lease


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
