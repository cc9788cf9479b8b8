"""Topic names, colours and the one custom protobuf schema of the trial MCAP logs."""

from __future__ import annotations

import re
import struct

from google.protobuf import descriptor_pb2

# The frame every pose, point cloud and scene entity is expressed in: the task region, origin at a
# corner, x/y in metres, z up.
REGION_FRAME = "region"
METADATA_NAME = "capreq"
ROBOT_TOPIC_RE = re.compile(r"^/robots/(\d+)_[^/]*/pose$")
POSITIONS_TOPIC = "/robots/positions"
REGION_TOPIC = "/region"
BLOCKS_TOPIC = "/blocks"
SCENE_TOPIC = "/scene"
COVERAGE_TOPIC = "/coverage"
EVENTS_TOPIC = "/events"
TEAM_NAME = "team"  # Log.name of team-wide events (TrialEvent.robot == -1)
COVERAGE_SCHEMA_NAME = "capreq.Coverage"

# One RGBA colour per agent type (by order of first appearance in the team), and per block kind.
TYPE_PALETTE = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
)
BLOCK_COLOURS = {"light": (240, 200, 40), "heavy": (120, 60, 20)}
OTHER_BLOCK_COLOUR = (200, 200, 200)


def safe_name(name: str) -> str:
    """A topic/entity-path-safe form of an agent-type name."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name) or "robot"


def robot_entity(index: int, agent_type: str) -> str:
    """Name of robot `index` in topics, frames and Log names, e.g. '3_largebot2'."""
    return f"{index}_{safe_name(agent_type)}"


def robot_topic(index: int, agent_type: str) -> str:
    """The PoseInFrame topic of one robot, e.g. '/robots/3_largebot2/pose'."""
    return f"/robots/{robot_entity(index, agent_type)}/pose"


def robot_from_log_name(name: str) -> int:
    """Inverse of the Log.name convention: '3_largebot2' -> 3, 'team' -> -1."""
    if name == TEAM_NAME:
        return -1
    head = name.split("_", 1)[0]
    return int(head) if head.lstrip("-").isdigit() else -1


def event_message(kind: str, detail: str) -> str:
    """Log.message of an event: 'kind' or 'kind: detail'."""
    return f"{kind}: {detail}" if detail else kind


def parse_event_message(message: str) -> tuple[str, str]:
    """Inverse of event_message."""
    kind, _, detail = message.partition(": ")
    return kind, detail


def coverage_schema_data() -> bytes:
    """Serialized FileDescriptorSet of `capreq.Coverage {double time_s = 1; double share = 2;}`.

    Foxglove has no scalar schema; a tiny custom protobuf keeps the share numeric, so Foxglove's
    Plot panel can plot `/coverage.share` and rerun decodes it by reflection.
    """
    field_type = descriptor_pb2.FieldDescriptorProto
    file_proto = descriptor_pb2.FileDescriptorProto(
        name="capreq/coverage.proto", package="capreq", syntax="proto3"
    )
    message = file_proto.message_type.add(name="Coverage")
    for number, name in ((1, "time_s"), (2, "share")):
        message.field.add(
            name=name, number=number, label=field_type.LABEL_OPTIONAL, type=field_type.TYPE_DOUBLE
        )
    return descriptor_pb2.FileDescriptorSet(file=[file_proto]).SerializeToString()


def encode_coverage(time_s: float, share: float) -> bytes:
    """Protobuf wire bytes of one capreq.Coverage (two fixed64 doubles, tags 1 and 2)."""
    return struct.pack("<BdBd", (1 << 3) | 1, time_s, (2 << 3) | 1, share)


def type_colours(robot_types: tuple[str, ...]) -> list[tuple[int, int, int]]:
    """RGB colour of each robot: one palette entry per distinct agent type."""
    order: dict[str, int] = {}
    for name in robot_types:
        order.setdefault(name, len(order))
    return [TYPE_PALETTE[order[name] % len(TYPE_PALETTE)] for name in robot_types]
