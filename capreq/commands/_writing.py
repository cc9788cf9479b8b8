"""What the commands that write into (or read from) an experiment folder share: the lock, Ctrl-C, freshness.

A command holds `capreq.pipeline.experiment_lock` while it writes, as `capreq run` does, so a second
writer is refused with the holder's PID (an `ExperimentBusyError`: exit 2 at the CLI's boundary)
before it writes anything. A command that runs trials also stops on Ctrl-C (SIGINT or SIGTERM):
`capreq.pipeline.StopOnSignal` kills the sweep's worker processes at once, the finished trials stay
on disk (the sweep writes each one atomically), and the command exits 130 with a line saying what was
kept and how to resume. A command that reads a derived artifact (the model, the plan) first asks
`capreq.pipeline.require_fresh` whether it was made from the artifacts now on disk (`check_fresh`:
refused, or with ``--allow-stale`` a warning). `check_out` holds an ``--out`` path to the format
written there. capreq.pipeline loads when the command runs, so `capreq --help` stays light.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import typer

INTERRUPTED = 130  # the exit status of a command stopped by Ctrl-C, as `capreq run` (docs/errors.md)
ALLOW_STALE_OPTION = typer.Option(
    False,
    "--allow-stale",
    help="Use a model or plan made from trials or labels that changed since (warn instead of refusing).",
)


def check_fresh(
    exp_dir: Path,
    artifacts: tuple[str, ...],
    *,
    allow_stale: bool = False,
    config: Path | str = "CONFIG",
    reads: Path | None = None,
) -> None:
    """Refuse `artifacts` of `exp_dir` when they are stale (`capreq.pipeline.require_fresh`); or warn.

    `reads` is the file the command reads when the user named it (``export MODEL_JSON``, ``allocate
    --model``): it is checked only when it is `exp_dir`'s own first artifact of `artifacts`.

    Raises
    ------
    StaleArtifactError
        Naming the artifact, what changed since and the stage to rerun (exit 2 at the boundary).

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:  # nothing recorded there: nothing to refuse
    ...     check_fresh(Path(tmp), ("model",))
    """
    from capreq.pipeline import artifact_path, require_fresh

    if reads is not None and reads.resolve() != artifact_path(exp_dir, artifacts[0]).resolve():
        return  # a model.json under another name: no stage made it
    warning = require_fresh(exp_dir, artifacts, allow_stale=allow_stale, config=str(config))
    if warning is not None:
        typer.secho(warning, fg=typer.colors.YELLOW, err=True)


def check_out(
    path: Path, suffixes: tuple[str, ...], written: str, *, not_named: tuple[str, ...] = ()
) -> None:
    """Refuse an ``--out`` path whose suffix is not that of the format written, or that names `not_named`.

    Raises
    ------
    typer.BadParameter
        Naming the path, the format and what to give instead (exit 2, a usage error).

    Examples
    --------
    >>> check_out(Path("data/rig/trials.parquet"), (".parquet",), "a Parquet trials table")
    >>> try:
    ...     check_out(Path("data/rig/model.json"), (".parquet",), "a Parquet trials table")
    ... except typer.BadParameter as exc:
    ...     print(exc)
    data/rig/model.json: writes a Parquet trials table; give a path ending in .parquet
    """
    if path.suffix.lower() not in suffixes:
        raise typer.BadParameter(
            f"{path}: writes {written}; give a path ending in {' or '.join(suffixes)}", param_hint="--out"
        )
    if path.name in not_named:
        raise typer.BadParameter(
            f"{path}: that name is another artifact of an experiment folder; writes {written}, "
            "give another name",
            param_hint="--out",
        )


@contextmanager
def experiment_writer(
    exp_dir: Path, *, target: Path | None = None, trials_dir: Path | None = None
) -> Iterator[Path]:
    """Hold `exp_dir`'s lock for the block; with `trials_dir`, Ctrl-C stops the trials and exits 130.

    Parameters
    ----------
    exp_dir : Path
        The experiment folder (``config.experiment_dir()``).
    target : Path, optional
        The file the command writes, when the user may point it elsewhere (``--out``): outside
        `exp_dir` the command writes nothing into the experiment, so it takes no lock.
    trials_dir : Path, optional
        The `trials.d` folder of the sweep the block runs; given, SIGINT and SIGTERM stop the
        sweep's workers and end the command with status 130, naming how many trials are kept there.

    Raises
    ------
    ExperimentBusyError
        When another process holds the lock (the message names its PID).

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp, experiment_writer(Path(tmp)) as folder:
    ...     (folder / ".capreq.lock").exists()
    True
    """
    from capreq.pipeline import StopOnSignal, experiment_lock, interrupted

    if target is not None and not target.resolve().is_relative_to(exp_dir.resolve()):
        yield exp_dir
        return
    with experiment_lock(exp_dir):
        if trials_dir is None:
            yield exp_dir
            return
        try:
            with StopOnSignal():
                yield exp_dir
        except (Exception, KeyboardInterrupt) as exc:
            # after the signal, an error from the stopped sweep (a broken pool) is part of the stop
            if not (isinstance(exc, KeyboardInterrupt) or interrupted()):
                raise
            typer.secho(stopped_line(trials_dir), fg=typer.colors.YELLOW, err=True)
            raise typer.Exit(INTERRUPTED) from None


def stopped_line(trials_dir: Path) -> str:
    """What an interrupted command kept and how to resume.

    Examples
    --------
    >>> stopped_line(Path("data/nowhere/trials.d"))
    'interrupted: 0 finished trials are kept in data/nowhere/trials.d/; run the same command to resume'
    """
    from capreq.pipeline import finished_trials

    kept = finished_trials(trials_dir)
    return f"interrupted: {kept} finished trials are kept in {trials_dir}/; run the same command to resume"
