"""A trial's MCAP in rerun: the native import on the trial's own time line, with the 2-D overlay."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pyarrow as pa

from capreq.trials import TrialRecord
from capreq.trials.trace import read_trial_mcap
from capreq.viz._style import RGB
from capreq.viz._trial import TRIAL_TIME, log_trial

MCAP_TIMELINES = ("message_log_time", "message_publish_time", "timestamp")  # rerun's MCAP import


def log_trial_mcap(
    rec: Any,
    mcap_path: str | Path,
    entity_prefix: str = "trial",
    colors: Mapping[str, RGB] | None = None,
    overlay: bool = True,
) -> TrialRecord | None:
    """A trial from its MCAP: rerun's native import under `<prefix>/mcap`, and (overlay=True) the
    trial read back with capreq.trials.trace and logged by log_trial under `<prefix>` (2-D map, events...).

    The MCAP's log time (nanoseconds since the trial started) becomes our `trial_time`, so the
    native 3-D entities and the 2-D overlay play on one time line. Returns the record (overlay) or None.
    """
    record = None
    if overlay:
        record = read_trial_mcap(mcap_path)
        log_trial(rec, record, entity_prefix, colors)
    log_mcap_native(rec, mcap_path, f"{entity_prefix.strip('/')}/mcap")
    return record


def log_mcap_native(rec: Any, mcap_path: str | Path, entity_prefix: str) -> int:
    """Only rerun's native import of an MCAP, under `entity_prefix`, on trial_time; chunk count."""
    from rerun.chunk import McapReader

    prefix = "/" + entity_prefix.strip("/")
    reader = McapReader(str(mcap_path), timeline_type="duration_ns")
    chunks = [_retimed(chunk, prefix + _as_child(chunk.entity_path)) for chunk in reader.stream()]
    rec.send_chunks(chunks)
    return len(chunks)


def _retimed(chunk: Any, entity_path: str) -> Any:
    """The chunk at `entity_path`, its MCAP log time renamed to trial_time (other MCAP clocks dropped)."""
    from rerun.chunk import Chunk

    if MCAP_TIMELINES[0] not in chunk.timeline_names:
        return chunk.with_entity_path(entity_path)
    batch = chunk.to_record_batch()
    fields, arrays = [], []
    for field, column in zip(batch.schema, batch.columns, strict=True):
        if field.name in MCAP_TIMELINES[1:] or field.name.startswith("rerun.controls"):
            continue
        if field.name == MCAP_TIMELINES[0]:
            meta = {**(field.metadata or {}), b"rerun:index_name": TRIAL_TIME.encode()}
            field = pa.field(TRIAL_TIME, field.type, field.nullable, meta)
        fields.append(field)
        arrays.append(column)
    meta = {k: v for k, v in (batch.schema.metadata or {}).items() if k != b"rerun:id"}
    meta[b"rerun:entity_path"] = entity_path.encode()
    renamed = pa.RecordBatch.from_arrays(arrays, schema=pa.schema(fields, metadata=meta))
    (out,) = Chunk.from_record_batch(renamed, index=TRIAL_TIME)
    return out


def _as_child(entity_path: str) -> str:
    """'/robots/0' stays '/robots/0'; the root '/' becomes '' so it lands on the prefix itself."""
    return "" if entity_path in ("", "/") else "/" + entity_path.strip("/")
