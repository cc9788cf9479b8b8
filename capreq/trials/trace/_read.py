"""Read a trial's MCAP log back into a TrialRecord, and its metadata (the topics: see the package)."""

from __future__ import annotations

import io
import json
import math
import os
import struct
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any, BinaryIO

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from capreq.errors import DataError
from capreq.trials._record import Block, TrialEvent, TrialRecord
from capreq.trials.trace._schema import (
    COVERAGE_TOPIC,
    EVENTS_TOPIC,
    METADATA_NAME,
    ROBOT_TOPIC_RE,
    SCENE_TOPIC,
    parse_event_message,
    robot_from_log_name,
)

Source = str | os.PathLike[str] | BinaryIO | IO[bytes] | bytes


def read_trial_metadata(source: Source) -> dict[str, str]:
    """The "capreq" metadata record of a trial MCAP, without reading its messages.

    Parameters
    ----------
    source : str, PathLike, binary file object or bytes
        The MCAP (a file-like source is read from its start).

    Returns
    -------
    dict of str to str
        The record's entries (see `trial_metadata`).

    Raises
    ------
    DataError
        When the file is missing, not a readable MCAP, or has no "capreq" metadata record.

    Examples
    --------
    >>> read_trial_metadata(b"not an mcap")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    capreq.errors.DataError: <bytes>: not a readable MCAP file: ...
    """
    with _open_source(source) as (stream, label):
        return _metadata(_reader(stream, label), label)


def read_trial_mcap(source: Source) -> TrialRecord:
    """Read a trial MCAP back into a TrialRecord (trajectory as arrays; yaw wrapped to (-pi, pi]).

    The inverse of `write_trial_mcap`: the outcome and the team come from the metadata record,
    times, poses, coverage, blocks and events from the messages.

    Parameters
    ----------
    source : str, PathLike, binary file object or bytes
        The MCAP (a file-like source is read from its start).

    Returns
    -------
    TrialRecord

    Raises
    ------
    DataError
        When the file is missing, damaged, not a readable MCAP, lacks the "capreq" metadata
        record or one of its keys, or its pose topics disagree with the robots it lists.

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
    >>> from capreq.trials.trace import write_trial_mcap
    >>> buffer = io.BytesIO()
    >>> write_trial_mcap(record, buffer)
    >>> back = read_trial_mcap(buffer)
    >>> back.completion_s, back.robot_types, back.coverage.tolist()
    (1.0, ('scout',), [0.1, 0.5, 0.96])
    """
    with _open_source(source) as (stream, label):
        reader = _reader(stream, label)
        meta = _metadata(reader, label)
        try:
            robot_types = tuple(json.loads(meta["robot_types"]))
            fields = _decode_messages(reader, len(robot_types), label)
            return TrialRecord(
                task=meta["task"],
                kind=meta["kind"],
                team_counts=tuple(int(c) for c in json.loads(meta["team_counts"])),
                robot_types=robot_types,
                trial=int(meta["trial"]),
                seed=int(meta["seed"]),
                completed=meta["completed"] == "true",
                completion_s=float(meta["completion_s"]),
                region_m=_region(meta["region_m"], label),
                failure=meta["failure"] or None,
                meta=json.loads(meta.get("trial_meta", "{}")),
                **fields,
            )
        except KeyError as exc:
            raise DataError(f"{label}: metadata record {METADATA_NAME!r} lacks key {exc.args[0]!r}") from None


@contextmanager
def _open_source(source: Source) -> Iterator[tuple[IO[bytes], str]]:
    """A seekable binary stream positioned at the start of the MCAP, and a label for errors."""
    if isinstance(source, (bytes, bytearray, memoryview)):
        yield io.BytesIO(bytes(source)), "<bytes>"
    elif isinstance(source, (str, os.PathLike)):
        path = Path(source)
        if not path.exists():
            raise DataError(f"{path}: trial MCAP not found")
        with path.open("rb") as handle:
            yield handle, str(path)
    elif source.seekable():
        source.seek(0)  # file-like sources are read from their start
        yield source, getattr(source, "name", "<stream>")
    else:
        yield io.BytesIO(source.read()), getattr(source, "name", "<stream>")


def _reader(stream: IO[bytes], label: str) -> Any:
    """An mcap reader that decodes protobuf messages with the descriptors stored in the file."""
    try:
        return make_reader(stream, decoder_factories=[DecoderFactory()])
    except (McapError, ValueError, EOFError) as exc:
        raise DataError(f"{label}: not a readable MCAP file: {exc}") from exc


def _metadata(reader: Any, label: str) -> dict[str, str]:
    """The first 'capreq' metadata record, or a DataError naming the file."""
    try:
        for record in reader.iter_metadata():
            if record.name == METADATA_NAME:
                return dict(record.metadata)
    except (McapError, ValueError, EOFError, struct.error) as exc:
        raise DataError(f"{label}: not a readable MCAP file: {exc}") from exc
    raise DataError(f"{label}: no {METADATA_NAME!r} metadata record; not a capreq trial log")


def _decode_messages(reader: Any, n_robots: int, label: str) -> dict[str, Any]:
    """Times, poses, coverage, blocks and events from the messages of a trial MCAP."""
    robot_rows: dict[int, list[tuple[int, float, float, float]]] = {i: [] for i in range(n_robots)}
    coverage_rows: list[tuple[int, float]] = []
    events: list[TrialEvent] = []
    blocks: tuple[Block, ...] = ()
    try:
        for _schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            topic = channel.topic
            match = ROBOT_TOPIC_RE.match(topic)
            if match:
                pose = decoded.pose
                yaw = 2.0 * math.atan2(pose.orientation.z, pose.orientation.w)
                robot_rows.setdefault(int(match.group(1)), []).append(
                    (message.log_time, pose.position.x, pose.position.y, _wrap(yaw))
                )
            elif topic == COVERAGE_TOPIC:
                coverage_rows.append((message.log_time, decoded.share))
            elif topic == EVENTS_TOPIC:
                kind, detail = parse_event_message(decoded.message)
                events.append(
                    TrialEvent(message.log_time / 1e9, robot_from_log_name(decoded.name), kind, detail)
                )
            elif topic == SCENE_TOPIC and not blocks:
                blocks = _blocks_from_scene(decoded)
    except (McapError, ValueError, EOFError, struct.error) as exc:
        raise DataError(f"{label}: damaged MCAP file: {exc}") from exc
    times, poses, coverage = _trajectory(robot_rows, coverage_rows, n_robots, label)
    return {"times": times, "poses": poses, "coverage": coverage, "blocks": blocks, "events": tuple(events)}


def _trajectory(
    robot_rows: dict[int, list[tuple[int, float, float, float]]],
    coverage_rows: list[tuple[int, float]],
    n_robots: int,
    label: str,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stack per-robot pose rows into (T,), (T, R, 3) and coverage (T,) or (0,)."""
    if set(robot_rows) != set(range(n_robots)):
        raise DataError(
            f"{label}: pose topics for robots {sorted(robot_rows)} but the metadata lists {n_robots} robots"
        )
    clock_rows = robot_rows[0] if n_robots else coverage_rows
    times_ns = np.array([row[0] for row in clock_rows], dtype=np.int64)
    poses = np.zeros((len(times_ns), n_robots, 3))
    for robot, rows in robot_rows.items():
        if len(rows) != len(times_ns):
            raise DataError(f"{label}: robot {robot} has {len(rows)} poses for {len(times_ns)} steps")
        if rows:
            poses[:, robot, :] = np.array([row[1:] for row in rows], dtype=float)
    coverage = np.array([row[1] for row in coverage_rows], dtype=float)
    if len(coverage) not in (0, len(times_ns)):
        raise DataError(f"{label}: {len(coverage)} coverage values for {len(times_ns)} steps")
    return times_ns / 1e9, poses, coverage


def _blocks_from_scene(update: Any) -> tuple[Block, ...]:
    """Blocks from the t = 0 SceneUpdate: entities 'block_<j>' carry kind/hidden in their metadata."""
    found = []
    for entity in update.entities:
        if not entity.id.startswith("block_") or not entity.cubes:
            continue
        tags = {pair.key: pair.value for pair in entity.metadata}
        position = entity.cubes[0].pose.position
        found.append(
            (
                int(entity.id.removeprefix("block_")),
                Block(tags.get("kind", "light"), position.x, position.y, tags.get("hidden") == "true"),
            )
        )
    return tuple(block for _, block in sorted(found, key=lambda item: item[0]))


def _region(text: str, label: str) -> tuple[float, float]:
    """(width, height) of the metadata's region_m, a JSON list of two numbers."""
    values = [float(v) for v in json.loads(text)]
    if len(values) != 2:
        raise DataError(f"{label}: metadata region_m must hold 2 numbers (width, height), got {text}")
    return values[0], values[1]


def _wrap(angle: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    wrapped = math.atan2(math.sin(angle), math.cos(angle))
    return math.pi if wrapped == -math.pi else wrapped
