"""Write one trial as an MCAP: the record's checks, its metadata record, and the atomic write.

The messages themselves are encoded in `_messages.py` (topics: see the package).
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Mapping
from typing import IO, Any, BinaryIO

import numpy as np

from capreq import __version__
from capreq.errors import DataError
from capreq.io import atomic_path
from capreq.space import team_id
from capreq.trials._record import TrialRecord
from capreq.trials.trace._messages import write_messages

Sink = str | os.PathLike[str] | BinaryIO | IO[bytes]


def write_trial_mcap(record: TrialRecord, sink: Sink, metadata: Mapping[str, Any] | None = None) -> None:
    """Write one trial as an MCAP file (a path, written atomically) or into a binary stream.

    The topics and the metadata record are described in capreq.trials.trace. A stream gets all
    bytes in one write, a path is written to a temporary file beside it and renamed into place,
    so neither ever holds half a log.

    Parameters
    ----------
    record : TrialRecord
        The trial (its times, poses and coverage must agree, see `check_record`).
    sink : str, PathLike or binary file object
        Where to write.
    metadata : mapping, optional
        Extra keys of the "capreq" metadata record (values are stored as str), e.g. digests;
        a key the record also sets must agree with it.

    Raises
    ------
    DataError
        When the record's arrays are inconsistent, or `metadata` contradicts the record.

    Examples
    --------
    >>> import numpy as np
    >>> from capreq.trials import TrialRecord
    >>> record = TrialRecord(
    ...     "look", "explore", (1, 0), ("scout",), 0, 7, True, 1.0,
    ...     times=np.array([0.0, 0.5, 1.0]),
    ...     poses=np.array([[[1.0, 0.3, 0.0]], [[1.0, 0.8, 0.0]], [[1.0, 1.3, 0.0]]]),
    ...     coverage=np.array([0.1, 0.5, 0.96]),
    ... )
    >>> import io
    >>> buffer = io.BytesIO()
    >>> write_trial_mcap(record, buffer, {"experiment": "demo"})
    >>> from capreq.trials.trace import read_trial_mcap, read_trial_metadata
    >>> back = read_trial_mcap(buffer.getvalue())
    >>> back.task, back.team_counts, back.times.tolist(), back.poses[-1].tolist()
    ('look', (1, 0), [0.0, 0.5, 1.0], [[1.0, 1.3, 0.0]])
    >>> read_trial_metadata(buffer)["experiment"]
    'demo'
    """
    check_record(record)
    entries = trial_metadata(record, metadata or {})
    if isinstance(sink, (str, os.PathLike)):
        # Never half an MCAP on disk: write a temp file beside the target, rename when closed.
        with atomic_path(sink, ".mcap") as tmp:
            write_messages(record, entries, tmp)
        return
    # A stream gets all bytes or none: build the file in memory, then hand it over in one write.
    buffer = io.BytesIO()
    write_messages(record, entries, buffer)
    sink.write(buffer.getvalue())


def check_record(record: TrialRecord) -> None:
    """Raise DataError unless times, poses and coverage have consistent shapes.

    Times must be finite, >= 0 and strictly increasing; poses (T, R, 3) for T times and R robots;
    coverage empty or one value per time; and steps need robots or coverage to carry them.

    Parameters
    ----------
    record : TrialRecord
        The trial to check.

    Raises
    ------
    DataError
        Naming the trial (task/team/trial) and what is inconsistent.

    Examples
    --------
    >>> import numpy as np
    >>> from capreq.trials import TrialRecord
    >>> record = TrialRecord(
    ...     "look", "explore", (1, 0), ("scout",), 0, 7, True, 1.0,
    ...     times=np.array([0.0, 0.5, 1.0]),
    ...     poses=np.array([[[1.0, 0.3, 0.0]], [[1.0, 0.8, 0.0]], [[1.0, 1.3, 0.0]]]),
    ...     coverage=np.array([0.1, 0.5, 0.96]),
    ... )
    >>> check_record(record)
    >>> record.coverage = np.array([0.5])
    >>> check_record(record)
    Traceback (most recent call last):
    ...
    capreq.errors.DataError: trial look/1-0/0: coverage has 1 values for 3 steps
    """
    times = np.asarray(record.times, dtype=float)
    poses = np.asarray(record.poses, dtype=float)
    coverage = np.asarray(record.coverage, dtype=float)
    n_steps, n_robots = len(times), len(record.robot_types)
    where = f"trial {record.task}/{team_id(record.team_counts)}/{record.trial}"
    if times.ndim != 1:
        raise DataError(f"{where}: times must be 1-D, got shape {times.shape}")
    if n_steps and poses.shape != (n_steps, n_robots, 3):
        raise DataError(f"{where}: poses must be (T={n_steps}, R={n_robots}, 3), got {poses.shape}")
    if len(coverage) not in (0, n_steps):
        raise DataError(f"{where}: coverage has {len(coverage)} values for {n_steps} steps")
    if n_steps and n_robots == 0 and len(coverage) == 0:
        raise DataError(f"{where}: {n_steps} steps but no robots and no coverage to carry them")
    if n_steps and not np.all(np.isfinite(times)):
        raise DataError(f"{where}: times must be finite")
    if n_steps > 1 and np.any(np.diff(times) <= 0):
        raise DataError(f"{where}: times must be strictly increasing")
    if n_steps and times[0] < 0:
        raise DataError(f"{where}: times must be >= 0 (MCAP log times are unsigned ns)")


def trial_metadata(record: TrialRecord, metadata: Mapping[str, Any]) -> dict[str, str]:
    """The "capreq" metadata record: the caller's keys plus what the record says about itself.

    Parameters
    ----------
    record : TrialRecord
        The trial.
    metadata : mapping
        The caller's keys (values are stored as str).

    Returns
    -------
    dict of str to str
        The caller's keys, then task, kind, team, team_counts, robot_types, trial, seed,
        completed, completion_s, failure, region_m, n_steps, n_events, trial_meta (JSON where not
        a plain word) and capreq_version.

    Raises
    ------
    DataError
        When a caller's key contradicts the record.

    Examples
    --------
    >>> import numpy as np
    >>> from capreq.trials import TrialRecord
    >>> record = TrialRecord(
    ...     "look", "explore", (1, 0), ("scout",), 0, 7, True, 1.0,
    ...     times=np.array([0.0, 0.5, 1.0]),
    ...     poses=np.array([[[1.0, 0.3, 0.0]], [[1.0, 0.8, 0.0]], [[1.0, 1.3, 0.0]]]),
    ...     coverage=np.array([0.1, 0.5, 0.96]),
    ... )
    >>> entries = trial_metadata(record, {"experiment": "demo"})
    >>> entries["experiment"], entries["team"], entries["completion_s"], entries["n_steps"]
    ('demo', '1-0', '1.0', '3')
    """
    own = {
        "task": record.task,
        "kind": record.kind,
        "team": team_id(record.team_counts),
        "team_counts": json.dumps([int(c) for c in record.team_counts]),
        "robot_types": json.dumps(list(record.robot_types)),
        "trial": str(int(record.trial)),
        "seed": str(int(record.seed)),
        "completed": "true" if record.completed else "false",
        "completion_s": repr(float(record.completion_s)),
        "failure": "" if record.failure is None else str(record.failure),
        "region_m": json.dumps([float(v) for v in record.region_m]),
        "n_steps": str(len(record.times)),
        "n_events": str(len(record.events)),
        "trial_meta": json.dumps(record.meta, sort_keys=True, default=str),
        "capreq_version": __version__,
    }
    entries = {str(key): str(value) for key, value in metadata.items()}
    for key, value in own.items():
        if key in entries and entries[key] != value:
            raise DataError(f"trial metadata: key {key!r} is {entries[key]!r} but the record says {value!r}")
        entries[key] = value
    return entries
