"""Trial MCAP logs: in-memory round trip, atomic writes, named errors, and rerun's view of the file."""

from __future__ import annotations

import io
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from capreq.errors import DataError
from capreq.trials._record import Block, TrialEvent, TrialRecord
from capreq.trials.trace import _messages as trace_messages
from capreq.trials.trace._read import read_trial_mcap, read_trial_metadata
from capreq.trials.trace._write import write_trial_mcap
from tests.helpers import REPO

RERUN = REPO / ".venv" / "bin" / "rerun"


def make_record(n_steps: int = 60, seed: int = 0) -> TrialRecord:
    """A hand-made trial: 4 robots of 3 types wandering, 2 blocks, 4 events."""
    rng = np.random.default_rng(seed)
    times = np.arange(n_steps) * 0.5 + 0.25
    poses = np.empty((n_steps, 4, 3))
    poses[..., :2] = rng.uniform(0.0, 6.0, (n_steps, 4, 2))
    poses[..., 2] = rng.uniform(-3.0, 3.0, (n_steps, 4))
    events = (
        TrialEvent(0.25, 0, "claimed", "block 0"),
        TrialEvent(3.3, 2, "pick_failed", "block 1"),
        TrialEvent(7.125, 2, "picked", "block 1"),
        TrialEvent(float(times[-1]), -1, "done"),
    )
    return TrialRecord(
        task="pick_mixed",
        kind="pick_mixed",
        team_counts=(0, 1, 0, 2, 1),
        robot_types=("smallbot2", "largebot2", "largebot2", "largebot3"),
        trial=3,
        seed=987654321,
        completed=True,
        completion_s=float(times[-1]),
        times=times,
        poses=poses,
        coverage=np.linspace(0.0, 0.75, n_steps),
        blocks=(Block("light", 1.0, 2.5), Block("heavy", 4.75, 0.5, hidden=True)),
        events=events,
        meta={"note": "hand-made", "pick_attempts": 3},
    )


def angle_gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| modulo 2 pi."""
    return np.abs(np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b)))))


def test_round_trip_in_memory() -> None:
    record = make_record()
    buffer = io.BytesIO()
    write_trial_mcap(record, buffer, {"config_digest": "d1g3st", "team": "0-1-0-2-1"})
    back = read_trial_mcap(buffer)
    np.testing.assert_allclose(back.times, record.times, atol=1e-9, rtol=0)
    np.testing.assert_allclose(back.poses[..., :2], record.poses[..., :2], atol=1e-12, rtol=0)
    assert angle_gap(back.poses[..., 2], record.poses[..., 2]).max() < 1e-12
    assert np.all(np.abs(back.poses[..., 2]) <= np.pi)
    np.testing.assert_allclose(back.coverage, record.coverage, atol=1e-15, rtol=0)
    assert back.events == record.events
    assert back.blocks == record.blocks
    for name in (
        "task",
        "kind",
        "team_counts",
        "robot_types",
        "trial",
        "seed",
        "completed",
        "completion_s",
        "region_m",
        "failure",
        "meta",
    ):
        assert getattr(back, name) == getattr(record, name), name
    meta = read_trial_metadata(buffer.getvalue())
    assert meta["config_digest"] == "d1g3st"
    assert (meta["task"], meta["team"], meta["trial"], meta["seed"]) == (
        "pick_mixed",
        "0-1-0-2-1",
        "3",
        "987654321",
    )
    assert meta["capreq_version"]


def test_uses_foxglove_protobuf_schemas() -> None:

    buffer = io.BytesIO()
    write_trial_mcap(make_record(5), buffer, {})
    summary = make_reader(io.BytesIO(buffer.getvalue())).get_summary()
    by_topic = {ch.topic: summary.schemas[ch.schema_id] for ch in summary.channels.values()}
    assert by_topic["/robots/3_largebot3/pose"].name == "foxglove.PoseInFrame"
    assert by_topic["/robots/positions"].name == "foxglove.PointCloud"
    assert by_topic["/events"].name == "foxglove.Log"
    assert by_topic["/scene"].name == "foxglove.SceneUpdate"
    assert {s.encoding for s in by_topic.values()} == {"protobuf"}
    assert all(ch.message_encoding == "protobuf" for ch in summary.channels.values())


def test_failed_trial_without_trajectory_round_trips(tmp_path: Path) -> None:
    record = TrialRecord(
        task="explore",
        kind="explore",
        team_counts=(1, 0),
        robot_types=("a",),
        trial=0,
        seed=1,
        completed=False,
        completion_s=float("nan"),
        failure="crash: ZeroDivisionError",
        events=(TrialEvent(0.0, -1, "crash", "boom"),),
    )
    path = tmp_path / "t" / "0.mcap"
    write_trial_mcap(record, path, {})
    back = read_trial_mcap(path)
    assert back.poses.shape == (0, 1, 3) and back.times.shape == (0,)
    assert not back.completed and np.isnan(back.completion_s)
    assert back.failure == "crash: ZeroDivisionError" and back.events == record.events


def test_exception_mid_write_leaves_no_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:

    calls = {"n": 0}
    original = trace_messages._Channels._pose

    def flaky(self, *args):
        calls["n"] += 1
        if calls["n"] == 50:
            raise RuntimeError("disk on fire")
        return original(self, *args)

    monkeypatch.setattr(trace_messages._Channels, "_pose", flaky)
    target = tmp_path / "traces" / "trial.mcap"
    with pytest.raises(RuntimeError, match="disk on fire"):
        write_trial_mcap(make_record(), target, {})
    assert calls["n"] == 50
    assert list(target.parent.iterdir()) == []  # neither the target nor a temp file
    stream = io.BytesIO()
    calls["n"] = 0
    with pytest.raises(RuntimeError):
        write_trial_mcap(make_record(), stream, {})
    assert stream.getvalue() == b""  # a stream gets all bytes or none


def test_named_errors(tmp_path: Path) -> None:
    record = make_record(4)
    with pytest.raises(DataError, match="task"):
        write_trial_mcap(record, io.BytesIO(), {"task": "explore"})  # contradicts the record
    bad = TrialRecord(**{**record.__dict__, "poses": np.zeros((4, 2, 3))})
    with pytest.raises(DataError, match=r"poses must be \(T=4, R=4, 3\)"):
        write_trial_mcap(bad, tmp_path / "bad.mcap", {})
    assert not (tmp_path / "bad.mcap").exists()
    with pytest.raises(DataError, match="not found"):
        read_trial_mcap(tmp_path / "missing.mcap")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap at all")
    with pytest.raises(DataError, match=r"junk\.mcap"):
        read_trial_mcap(junk)
    buffer = io.BytesIO()
    write_trial_mcap(record, buffer, {})
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(buffer.getvalue()[: len(buffer.getvalue()) // 2])
    with pytest.raises(DataError, match=r"truncated\.mcap"):
        read_trial_mcap(truncated)


@pytest.mark.skipif(not RERUN.exists(), reason="rerun CLI not installed")
def test_rerun_converts_robots_to_real_entities(tmp_path: Path) -> None:
    from rerun.chunk import RrdReader

    mcap = tmp_path / "trial.mcap"
    rrd = tmp_path / "trial.rrd"
    write_trial_mcap(make_record(20), mcap, {"config_digest": "x"})
    env = {"RERUN_ANALYTICS": "0", "PATH": str(RERUN.parent) + ":/usr/bin:/bin", "HOME": str(tmp_path)}
    subprocess.run([str(RERUN), "analytics", "disable"], env=env, capture_output=True, timeout=60)
    done = subprocess.run(
        [str(RERUN), "mcap", "convert", str(mcap), "-o", str(rrd)],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    components: dict[str, set[str]] = {}
    rows: dict[str, int] = {}
    frames: dict[str, set[str]] = {}
    for chunk in RrdReader(rrd).stream():
        batch = chunk.to_record_batch()
        components.setdefault(chunk.entity_path, set()).update(batch.schema.names)
        if not chunk.is_static:
            rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
        if "CoordinateFrame:frame" in batch.schema.names:
            values = batch.column("CoordinateFrame:frame").to_pylist()
            frames.setdefault("CoordinateFrame:frame", set()).update(v for cell in values for v in cell or [])
    for robot in ("0_smallbot2", "1_largebot2", "2_largebot2", "3_largebot3"):
        path = f"/robots/{robot}/pose"
        assert "InstancePoses3D:translations" in components[path], components[path]
        assert rows[path] == 20
    assert "Points3D:positions" in components["/robots/positions"]
    assert "Points3D:colors" in components["/robots/positions"]
    assert "Points3D:positions" in components["/blocks"]
    assert "TextLog:text" in components["/events"]
    assert "capreq" in components["/__mcap_metadata"]
    # Everything is drawn in the one named frame "region" (a single tree: rerun renders it).
    assert frames["CoordinateFrame:frame"] == {"region"}


def test_concurrent_writers_do_not_mix_channels() -> None:

    records = [make_record(30, seed) for seed in range(4)]

    def write(record: TrialRecord) -> bytes:
        buffer = io.BytesIO()
        write_trial_mcap(record, buffer, {"config_digest": str(record.seed)})
        return buffer.getvalue()

    with ThreadPoolExecutor(4) as pool:
        blobs = list(pool.map(write, records))
    for record, blob in zip(records, blobs, strict=True):
        back = read_trial_mcap(blob)
        np.testing.assert_allclose(back.poses[..., :2], record.poses[..., :2], atol=1e-12, rtol=0)
        assert back.events == record.events


def test_picked_blocks_leave_the_block_cloud() -> None:

    buffer = io.BytesIO()
    write_trial_mcap(make_record(30), buffer, {})
    reader = make_reader(io.BytesIO(buffer.getvalue()), decoder_factories=[DecoderFactory()])
    clouds, deletions = [], []
    for _, channel, message, decoded in reader.iter_decoded_messages(topics=["/blocks", "/scene"]):
        if channel.topic == "/blocks":
            clouds.append((message.log_time, len(decoded.data) // decoded.point_stride))
        else:
            deletions += [(message.log_time, d.id) for d in decoded.deletions]
    # Two blocks at t = 0; "picked: block 1" at 7.125 s leaves one, and deletes its cube.
    assert clouds == [(0, 2), (7_125_000_000, 1)]
    assert deletions == [(7_125_000_000, "block_1")]
    assert read_trial_mcap(buffer).blocks == make_record(30).blocks  # the reader keeps all blocks
