"""A trial's record as Foxglove protobuf messages on the channels of its MCAP (topics: see the package).

`write_messages` opens a private foxglove context per trial, writes the metadata record and logs
the static scene (region, blocks) and every step (poses, point clouds, coverage, events).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import IO, Any

import foxglove
import numpy as np
from foxglove import channels as fc
from foxglove import messages as fm
from foxglove.mcap import MCAPCompression, MCAPWriteOptions

from capreq.trials._record import Block, TrialEvent, TrialRecord
from capreq.trials.trace._schema import (
    BLOCK_COLOURS,
    BLOCKS_TOPIC,
    COVERAGE_SCHEMA_NAME,
    COVERAGE_TOPIC,
    EVENTS_TOPIC,
    METADATA_NAME,
    OTHER_BLOCK_COLOUR,
    POSITIONS_TOPIC,
    REGION_FRAME,
    REGION_TOPIC,
    SCENE_TOPIC,
    TEAM_NAME,
    coverage_schema_data,
    encode_coverage,
    event_message,
    robot_entity,
    robot_topic,
    type_colours,
)

NS = 1_000_000_000
BLOCK_DETAIL_RE = re.compile(r"^block (\d+)\b")  # the simulator's event detail, e.g. "block 2"
ROBOT_HEIGHT_M = 0.15  # z of the robot markers, so they sit above the blocks
BLOCK_SIZE_M = {"light": 0.2, "heavy": 0.3}
POINT_DTYPE = np.dtype(
    [
        ("x", "<f4"),
        ("y", "<f4"),
        ("z", "<f4"),
        ("red", "u1"),
        ("green", "u1"),
        ("blue", "u1"),
        ("alpha", "u1"),
    ]
)


def write_messages(record: TrialRecord, entries: dict[str, str], target: Path | IO[bytes]) -> None:
    """Log every message of `record` and the metadata record into a fresh MCAP at `target`."""
    # A private context per trial: concurrent trials in threads never share channels or sinks.
    context = foxglove.Context()
    # Trials already run in parallel processes; extra zstd threads would only contend for the cores.
    options = MCAPWriteOptions(compression=MCAPCompression.Zstd, compression_threads=0)
    with foxglove.open_mcap(target, allow_overwrite=True, context=context, writer_options=options) as writer:
        writer.write_metadata(METADATA_NAME, entries)
        channels = _Channels(context, record)
        channels.log_static(record)
        channels.log_steps(record)


class _Channels:
    """The channels of one trial log and the per-message encoders."""

    def __init__(self, context: Any, record: TrialRecord) -> None:
        """Open every channel on `context`."""
        self.fm = fm
        self.poses = [
            fc.PoseInFrameChannel(robot_topic(i, name), context=context)
            for i, name in enumerate(record.robot_types)
        ]
        self.positions = fc.PointCloudChannel(POSITIONS_TOPIC, context=context)
        self.region = fc.PointCloudChannel(REGION_TOPIC, context=context)
        self.blocks = fc.PointCloudChannel(BLOCKS_TOPIC, context=context)
        self.scene = fc.SceneUpdateChannel(SCENE_TOPIC, context=context)
        self.events = fc.LogChannel(EVENTS_TOPIC, context=context)
        schema = foxglove.Schema(name=COVERAGE_SCHEMA_NAME, encoding="protobuf", data=coverage_schema_data())
        self.coverage = foxglove.Channel(
            COVERAGE_TOPIC, schema=schema, message_encoding="protobuf", context=context
        )
        self.fields = _packed_fields(fm)
        self.identity = fm.Pose(position=fm.Vector3(), orientation=fm.Quaternion(w=1.0))

    def log_static(self, record: TrialRecord) -> None:
        """Region outline and blocks at t = 0, as point clouds (rerun) and a SceneUpdate (Foxglove)."""
        fm = self.fm
        width, height = (float(v) for v in record.region_m)
        outline = _outline(width, height)
        self.region.log(self._cloud(0, outline, [(90, 90, 90)] * len(outline), 255), log_time=0)
        self.block_list = list(record.blocks)
        self.block_present = [True] * len(record.blocks)
        self.block_seen = [not b.hidden for b in record.blocks]
        if record.blocks:
            self._log_blocks(0)
        corners = [fm.Point3(x=x, y=y) for x, y in ((0, 0), (width, 0), (width, height), (0, height))]
        region = fm.SceneEntity(
            timestamp=_stamp(fm, 0),
            frame_id=REGION_FRAME,
            id="region",
            lines=[
                fm.LinePrimitive(
                    type=fm.LinePrimitiveLineType.LineLoop,
                    pose=self.identity,
                    thickness=0.03,
                    points=corners,
                    color=fm.Color(r=0.4, g=0.4, b=0.4, a=1.0),
                )
            ],
        )
        entities = [region, *(self._block_entity(j, block) for j, block in enumerate(record.blocks))]
        self.scene.log(fm.SceneUpdate(entities=entities), log_time=0)

    def _log_blocks(self, t_ns: int) -> None:
        """The blocks still in the region as a point cloud; hidden ones faint until found."""
        keep = [j for j, present in enumerate(self.block_present) if present]
        xy = [(self.block_list[j].x, self.block_list[j].y) for j in keep]
        colours = [BLOCK_COLOURS.get(self.block_list[j].kind, OTHER_BLOCK_COLOUR) for j in keep]
        alpha = [255 if self.block_seen[j] else 90 for j in keep]
        self.blocks.log(self._cloud(t_ns, xy, colours, alpha, z=0.1), log_time=t_ns)

    def _track_block(self, event: TrialEvent, t_ns: int) -> None:
        """'picked'/'found' events on 'block <j>' update the block cloud and delete picked cubes."""
        match = BLOCK_DETAIL_RE.match(event.detail)
        if event.kind not in ("picked", "found") or not match:
            return
        index = int(match.group(1))
        if not 0 <= index < len(self.block_list):
            return
        if event.kind == "found":
            self.block_seen[index] = True
        else:
            self.block_present[index] = False
            self.scene.log(
                self.fm.SceneUpdate(
                    deletions=[
                        self.fm.SceneEntityDeletion(timestamp=_stamp(self.fm, t_ns), id=f"block_{index}")
                    ]
                ),
                log_time=t_ns,
            )
        self._log_blocks(t_ns)

    def _block_entity(self, index: int, block: Block) -> Any:
        """One block as a SceneEntity cube; kind and hidden ride along as entity metadata."""
        fm = self.fm
        size = BLOCK_SIZE_M.get(block.kind, 0.2)
        red, green, blue = (c / 255 for c in BLOCK_COLOURS.get(block.kind, OTHER_BLOCK_COLOUR))
        cube = fm.CubePrimitive(
            pose=fm.Pose(
                position=fm.Vector3(x=float(block.x), y=float(block.y), z=size / 2),
                orientation=fm.Quaternion(w=1.0),
            ),
            size=fm.Vector3(x=size, y=size, z=size),
            color=fm.Color(r=red, g=green, b=blue, a=0.35 if block.hidden else 1.0),
        )
        tags = [
            fm.KeyValuePair(key="kind", value=block.kind),
            fm.KeyValuePair(key="hidden", value="true" if block.hidden else "false"),
        ]
        return fm.SceneEntity(
            timestamp=_stamp(fm, 0), frame_id=REGION_FRAME, id=f"block_{index}", metadata=tags, cubes=[cube]
        )

    def log_steps(self, record: TrialRecord) -> None:
        """Per step: each robot's pose, all robots as a point cloud, coverage; events in time order."""
        times_ns = [_ns(t) for t in np.asarray(record.times, dtype=float)]
        poses = np.asarray(record.poses, dtype=float)
        coverage = np.asarray(record.coverage, dtype=float)
        colours = type_colours(record.robot_types)
        names = [robot_entity(i, name) for i, name in enumerate(record.robot_types)]
        pending = list(record.events)
        # One structured array for the whole trial: per step the cloud is a slice's bytes.
        team_points = _points(poses[..., :2], colours, 255, ROBOT_HEIGHT_M) if self.poses else None
        for step, t_ns in enumerate(times_ns):
            # Interleave the events so the file's data section stays in log-time order.
            while pending and _ns(pending[0].time_s) <= t_ns:
                self._log_event(pending.pop(0), names)
            for robot, channel in enumerate(self.poses):
                x, y, yaw = poses[step, robot]
                channel.log(self._pose(t_ns, x, y, yaw), log_time=t_ns)
            if team_points is not None:
                self.positions.log(self._cloud_message(t_ns, team_points[step].tobytes()), log_time=t_ns)
            if len(coverage):
                self.coverage.log(encode_coverage(t_ns / NS, float(coverage[step])), log_time=t_ns)
        for event in pending:
            self._log_event(event, names)

    def _pose(self, t_ns: int, x: float, y: float, yaw: float) -> Any:
        """A PoseInFrame at (x, y, 0) heading yaw about +z."""
        fm = self.fm
        half = 0.5 * float(yaw)
        return fm.PoseInFrame(
            timestamp=_stamp(fm, t_ns),
            frame_id=REGION_FRAME,
            pose=fm.Pose(
                position=fm.Vector3(x=float(x), y=float(y), z=0.0),
                orientation=fm.Quaternion(x=0.0, y=0.0, z=math.sin(half), w=math.cos(half)),
            ),
        )

    def _cloud(
        self, t_ns: int, xy: Any, colours: list[tuple[int, int, int]], alpha: Any, z: float = 0.0
    ) -> Any:
        """A PointCloud of points (x, y, z) with per-point RGBA."""
        points = _points(np.asarray(xy, dtype=float).reshape(-1, 2), colours, alpha, z)
        return self._cloud_message(t_ns, points.tobytes())

    def _cloud_message(self, t_ns: int, data: bytes) -> Any:
        """A PointCloud message around packed POINT_DTYPE records."""
        return self.fm.PointCloud(
            timestamp=_stamp(self.fm, t_ns),
            frame_id=REGION_FRAME,
            pose=self.identity,
            point_stride=POINT_DTYPE.itemsize,
            fields=self.fields,
            data=data,
        )

    def _log_event(self, event: TrialEvent, names: list[str]) -> None:
        """One event as a foxglove.Log named after its robot (or 'team')."""
        fm = self.fm
        t_ns = _ns(event.time_s)
        name = names[event.robot] if 0 <= event.robot < len(names) else TEAM_NAME
        self.events.log(
            fm.Log(
                timestamp=_stamp(fm, t_ns),
                level=_level(fm, event.kind),
                message=event_message(event.kind, event.detail),
                name=name,
            ),
            log_time=t_ns,
        )
        self._track_block(event, t_ns)


def _packed_fields(fm: Any) -> list[Any]:
    """One Foxglove PackedElementField (name, byte offset, numeric type) per POINT_DTYPE field."""
    layout, names = POINT_DTYPE.fields, POINT_DTYPE.names
    if layout is None or names is None:  # pragma: no cover - POINT_DTYPE is a structured dtype
        raise TypeError("POINT_DTYPE must be a structured dtype")
    return [
        fm.PackedElementField(name=name, offset=layout[name][1], type=_numeric_type(fm, layout[name][0]))
        for name in names
    ]


def _points(xy: np.ndarray, colours: list[tuple[int, int, int]], alpha: Any, z: float) -> np.ndarray:
    """Packed points (..., N) of POINT_DTYPE from xy (..., N, 2) and one RGB colour per point."""
    points = np.zeros(xy.shape[:-1], dtype=POINT_DTYPE)
    points["x"], points["y"], points["z"] = xy[..., 0], xy[..., 1], z
    rgb = np.asarray(colours, dtype=np.uint8).reshape(-1, 3)
    points["red"], points["green"], points["blue"] = rgb[:, 0], rgb[:, 1], rgb[:, 2]
    points["alpha"] = alpha
    return points


def _ns(seconds: float) -> int:
    """Trial seconds to integer nanoseconds (MCAP log time), clamped at 0."""
    return max(0, round(float(seconds) * NS))


def _stamp(fm: Any, t_ns: int) -> Any:
    """A foxglove Timestamp for t_ns nanoseconds."""
    return fm.Timestamp(t_ns // NS, t_ns % NS)


def _level(fm: Any, kind: str) -> Any:
    """Log level of an event kind: failures warn, crashes are errors, the rest is information."""
    if "crash" in kind or "error" in kind:
        return fm.LogLevel.Error
    if "fail" in kind or "lost" in kind or "timeout" in kind:
        return fm.LogLevel.Warning
    return fm.LogLevel.Info


def _numeric_type(fm: Any, dtype: np.dtype) -> Any:
    """Foxglove PackedElementField type of a numpy field dtype."""
    return (
        fm.PackedElementFieldNumericType.Float32
        if dtype.kind == "f"
        else fm.PackedElementFieldNumericType.Uint8
    )


def _outline(width: float, height: float, spacing: float = 0.1) -> np.ndarray:
    """Points every `spacing` metres along the region's border (a dotted outline in rerun)."""
    edges = []
    for (x0, y0), (x1, y1) in (
        ((0, 0), (width, 0)),
        ((width, 0), (width, height)),
        ((width, height), (0, height)),
        ((0, height), (0, 0)),
    ):
        n = max(1, math.ceil(math.hypot(x1 - x0, y1 - y0) / spacing))
        s = np.arange(n) / n
        edges.append(np.column_stack([x0 + s * (x1 - x0), y0 + s * (y1 - y0)]))
    return np.vstack(edges)
