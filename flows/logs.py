"""Where a run's logs go: Prefect's API (the UI, `prefect flow-run logs`), a file per run, the console.

Every stage logs what it read, did and wrote through Prefect's run logger. Those records always reach
the API and the run's log file `runs/<stamp>.log` in the experiment folder (tracebacks included);
`capreq run` keeps them off the console unless `--verbose`, because its summary says what happened
in one line per stage and one line for an error.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from capreq.pipeline import ARTIFACTS, StageRecord

RUN_LOGGERS = ("prefect.flow_runs", "prefect.task_runs")
FORMAT = "%(asctime)s %(levelname)-7s %(run)s: %(message)s"


class _NotRunLogs(logging.Filter):
    """Drop flow- and task-run records (Prefect's failure tracebacks among them) from a console handler."""

    def filter(self, record: logging.LogRecord) -> bool:
        """True for records that are not a run's own logs."""
        return not record.name.startswith(RUN_LOGGERS) and record.name != "prefect.engine"


_FILTER = _NotRunLogs()


def quiet_console(quiet: bool = True) -> None:
    """Keep (or, with quiet=False, put back) the run logs off the console handlers of the root logger."""
    for handler in logging.getLogger().handlers:
        if type(handler).__name__ == "PrefectConsoleHandler":
            if quiet:
                handler.addFilter(_FILTER)
            else:
                handler.removeFilter(_FILTER)


class _RunFormatter(logging.Formatter):
    """Name the task or flow run a record comes from ('task learn-a1b', 'flow tiny'), else its logger."""

    def format(self, record: logging.LogRecord) -> str:
        """The record with a `run` field."""
        task, flow = getattr(record, "task_run_name", None), getattr(record, "flow_run_name", None)
        record.run = f"task {task}" if task else f"flow {flow}" if flow else record.name
        return super().format(record)


@contextmanager
def run_log(path: str | Path) -> Iterator[Path]:
    """Append the run loggers' records (INFO and up) to `path` for the length of the block."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handler = logging.FileHandler(path, encoding="utf-8")
    handler.setLevel(logging.INFO)
    handler.setFormatter(_RunFormatter(FORMAT))
    loggers = [logging.getLogger(name) for name in (*RUN_LOGGERS, "capreq")]
    for logger in loggers:
        logger.addHandler(handler)
    try:
        yield path
    finally:
        for logger in loggers:
            logger.removeHandler(handler)
        handler.close()


def run_logger() -> logging.Logger | logging.LoggerAdapter:
    """The current Prefect run's logger, or the `capreq.flows` logger outside a run."""
    try:
        from prefect import get_run_logger

        return get_run_logger()
    except Exception:  # outside a run context Prefect raises MissingContextError
        return logging.getLogger("capreq.flows")


def listing(digests: dict[str, str | None]) -> str:
    """Artifacts as 'trials.parquet (3f2a9c1b), ...' with the first digits of their digests."""
    return ", ".join(
        ARTIFACTS.get(name, name) + (f" ({digest[:8]})" if digest else " (not on disk)")
        for name, digest in digests.items()
    )


def outcome_line(record: StageRecord, digests: dict[str, str | None]) -> str:
    """The log line of a stage's end: 'learn: ran (--only learn) in 1.2 s; wrote ...'."""
    why = f" ({record.note})" if record.note else " (config, inputs and code unchanged)"
    verb = "wrote" if record.status == "ran" else "kept"
    return f"{record.stage}: {record.status}{why} in {record.seconds:.1f} s; {verb} {listing(digests)}"
