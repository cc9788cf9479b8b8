"""Recording files and viewers: save .rrd atomically, read one back, open the desktop or web viewer."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from capreq.errors import DataError
from capreq.io import atomic_path

APPLICATION_ID = "capreq"

Builder = Callable[[Any], Any]  # builder(rec) logs into rec and returns a blueprint (or None)


def analytics_off() -> None:
    """Keep rerun from phoning home (and from its DNS look-ups) in this process and its children."""
    os.environ.setdefault("RERUN_ANALYTICS", "0")


def new_stream(recording_id: str, application_id: str = APPLICATION_ID) -> Any:
    """A fresh rerun.RecordingStream that logs only our own timelines (no wall-clock log_time)."""
    analytics_off()
    import rerun as rr

    rec = rr.RecordingStream(application_id, recording_id=recording_id)
    # Wall-clock stamps would make the first look land on "log_time" instead of the trial's time.
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    return rec


def save_recording(
    path: str | os.PathLike[str],
    builder: Builder,
    *,
    recording_id: str | None = None,
    application_id: str = APPLICATION_ID,
) -> Path:
    """Run `builder(rec)` against a new stream saved to `path` (.rrd), atomically; send its blueprint.

    The stream logs only the timelines the builder sets (no wall-clock log time). The file is
    written beside `path` and renamed into place once the recording is complete, so a failing
    builder leaves the previous file, if any, untouched.

    Parameters
    ----------
    path : str or PathLike
        Where the recording goes (its folder is created).
    builder : callable
        ``builder(rec)`` logs into the rerun.RecordingStream `rec` (e.g. with `log_trial`) and
        returns a blueprint for the viewer's first layout, or None.
    recording_id : str, optional
        The recording's id (default: the file's stem).
    application_id : str, default "capreq"
        The rerun application id.

    Returns
    -------
    Path
        `path`.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import rerun as rr
    >>> def build(rec):
    ...     rec.log("note", rr.TextDocument("hello"), static=True)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = save_recording(Path(tmp) / "note.rrd", build)
    ...     rows = read_recording(path)
    >>> path.name, rows["/note"][0].values
    ('note.rrd', {'TextDocument:text': ['hello']})
    """
    target = Path(path)
    with atomic_path(target, ".rrd") as tmp:
        rec = new_stream(recording_id or target.stem, application_id)
        rec.save(tmp)
        try:
            blueprint = builder(rec)
            if blueprint is not None:
                rec.send_blueprint(blueprint)
            rec.flush()
        finally:
            # Closing the file sink writes the footer (manifest); only then is the file complete.
            rec.disconnect()
    return target


@dataclass(frozen=True)
class LoggedRow:
    """One logged row of one entity: its time points and its component values."""

    times: dict[str, Any]
    values: dict[str, Any]


def read_recording(path: str | os.PathLike[str]) -> dict[str, list[LoggedRow]]:
    """Everything an .rrd holds, per entity path: rows in time order, components by 'Archetype:field'.

    Parameters
    ----------
    path : str or PathLike
        An .rrd file (e.g. one `save_recording` wrote).

    Returns
    -------
    dict of str to list of LoggedRow
        Per entity path ("/trial/map/robots", ...): its rows, static ones first, then by time. Each
        row holds its time points (`times`, by timeline) and its non-null component values
        (`values`, by "Archetype:field"). rerun's own entities ("/__properties") are included.

    Raises
    ------
    DataError
        When the file does not exist.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import rerun as rr
    >>> def build(rec):
    ...     for step in range(3):
    ...         rec.set_time("step", sequence=step)
    ...         rec.log("value", rr.Scalars(step * 0.5))
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     rows = read_recording(save_recording(Path(tmp) / "values.rrd", build))
    >>> [(row.times["step"], row.values["Scalars:scalars"]) for row in rows["/value"]]
    [(0, [0.0]), (1, [0.5]), (2, [1.0])]
    >>> read_recording("missing.rrd")
    Traceback (most recent call last):
    ...
    capreq.errors.DataError: missing.rrd: recording not found
    """
    path = Path(path)
    if not path.exists():
        raise DataError(f"{path}: recording not found")
    from rerun.chunk import RrdReader

    rows: dict[str, list[LoggedRow]] = {}
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        timelines = set(chunk.timeline_names)
        names = [n for n in batch.schema.names if not n.startswith("rerun.controls")]
        for record in batch.to_pylist():
            times = {n: record[n] for n in names if n in timelines}
            values = {n: record[n] for n in names if n not in timelines and record[n] is not None}
            rows.setdefault(chunk.entity_path, []).append(LoggedRow(times, values))
    for entity_rows in rows.values():
        entity_rows.sort(key=_time_key)  # static rows first, then by time (stable within a time)
    return rows


def _time_key(row: LoggedRow) -> tuple:
    """Sort key of a row: static before temporal, then the time points as numbers."""

    def number(value: Any) -> float:
        for attribute in ("total_seconds", "timestamp"):  # Timedelta / Timestamp
            if hasattr(value, attribute):
                return float(getattr(value, attribute)())
        return float(value)

    return (bool(row.times), tuple(number(row.times[name]) for name in sorted(row.times)))


def latest(rows: dict[str, list[LoggedRow]], entity: str, component: str) -> Any:
    """The last logged value of `component` at `entity` (static or at the latest time)."""
    for row in reversed(rows.get(entity, [])):
        if component in row.values:
            return row.values[component]
    raise KeyError(f"{entity} has no {component}; it has {_components(rows.get(entity, []))}")


def _components(entity_rows: Iterable[LoggedRow]) -> list[str]:
    """Component names present in some rows."""
    return sorted({name for row in entity_rows for name in row.values})
