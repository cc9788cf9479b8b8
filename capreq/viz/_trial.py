"""Trials in rerun: region, blocks, robots coloured by agent type, paths, coverage and the event log."""

from __future__ import annotations

import re
import weakref
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from capreq.errors import DataError
from capreq.trials import TrialRecord
from capreq.viz._style import BLOCK_RGB, HIDDEN_BLOCK_RGB, PALETTE, REGION_RGB, RGB, colors_for

TRIAL_TIME = "trial_time"  # seconds since the trial started, a duration timeline
ROBOT_RADIUS_M = 0.15
HEADING_M = 0.35
WARN_KINDS = frozenset({"pick_failed", "yielded", "not_completed", "lost", "crashed"})
_BLOCK_REF = re.compile(r"block\s+(\d+)")


_PALETTES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_SERIES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def recording_palette(
    rec: Any, agent_types: Sequence[str], colors: Mapping[str, RGB] | None = None
) -> dict[str, RGB]:
    """Colours per agent type, consistent within one recording: given ones first, then first seen."""
    palette = _PALETTES.setdefault(rec, {})
    for name, rgb in (colors or {}).items():
        palette.setdefault(name, tuple(rgb))
    for name in agent_types:
        palette.setdefault(name, PALETTE[len(palette) % len(PALETTE)])
    return palette


def robot_names(record: TrialRecord) -> list[str]:
    """Readable robot names, e.g. '0 smallbot_1' (index, then agent type)."""
    return [f"{i} {name}" for i, name in enumerate(record.robot_types)]


def team_text(record: TrialRecord) -> str:
    """The team as counts joined by '-', the same id the sample stage uses."""
    return "-".join(str(int(c)) for c in record.team_counts)


def log_trial(
    rec: Any, record: TrialRecord, entity_prefix: str = "trial", colors: Mapping[str, RGB] | None = None
) -> str:
    """Log one trial under `entity_prefix` on the `trial_time` timeline; returns the prefix used.

    Logs the region as a map (y up), the robots moving with their headings and whole paths
    (coloured by agent type), the blocks (hidden ones dim until found, picked ones vanish), the
    coverage curve, the event log and a markdown summary.

    Parameters
    ----------
    rec : rerun.RecordingStream
        The stream to log into (see `save_recording`).
    record : TrialRecord
        The trial: its team, poses over time, coverage, blocks and events.
    entity_prefix : str, default "trial"
        Where under the recording the trial goes ("trial/map/robots", ...).
    colors : mapping of str to RGB, optional
        Colours of agent types; the others get the next palette colour, the same one for a type
        throughout a recording.

    Returns
    -------
    str
        The prefix used (`entity_prefix` without surrounding slashes), for `trial_blueprint`.

    Raises
    ------
    DataError
        When the poses' shape disagrees with the times and the robots.

    Examples
    --------
    One scout crossing a 3 m region in 2 s:

    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from capreq.trials import TrialRecord
    >>> from capreq.viz import read_recording, save_recording
    >>> record = TrialRecord(
    ...     "look", "explore", (1,), ("scout",), trial=0, seed=0, completed=True, completion_s=2.0,
    ...     region_m=(3.0, 3.0), times=np.array([0.0, 1.0, 2.0]),
    ...     poses=np.array([[[0.5, 1.5, 0.0]], [[1.5, 1.5, 0.0]], [[2.5, 1.5, 0.0]]]),
    ...     coverage=np.array([0.3, 0.6, 0.96]),
    ... )
    >>> def build(rec):
    ...     log_trial(rec, record)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     rows = read_recording(save_recording(Path(tmp) / "trial.rrd", build))
    >>> sorted(entity for entity in rows if entity.startswith("/trial"))  # doctest: +NORMALIZE_WHITESPACE
    ['/trial/coverage', '/trial/map', '/trial/map/headings', '/trial/map/paths', '/trial/map/region',
     '/trial/map/robots', '/trial/summary']
    """
    import rerun as rr

    prefix = entity_prefix.strip("/")
    palette = recording_palette(rec, record.robot_types, colors)
    # Flip y so the map reads like a map (rerun's 2-D views put y downwards, like an image).
    rec.log(f"{prefix}/map", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
    width, height = (float(v) for v in record.region_m)
    rec.log(
        f"{prefix}/map/region",
        rr.Boxes2D(
            mins=[0.0, 0.0],
            sizes=[width, height],
            colors=[REGION_RGB],
            labels=[record.task],
            show_labels=False,
        ),
        static=True,
    )
    _log_robots(rec, record, prefix, palette)
    _log_blocks(rec, record, prefix)
    _log_coverage(rec, record, prefix)
    _log_events(rec, record, prefix)
    rec.log(
        f"{prefix}/summary", rr.TextDocument(trial_markdown(record), media_type="text/markdown"), static=True
    )
    return prefix


def log_trials(
    rec: Any,
    records: Sequence[TrialRecord],
    entity_prefix: str = "team",
    colors: Mapping[str, RGB] | None = None,
) -> list[str]:
    """Log several trials (of one team) side by side, one sub-prefix `trial_<n>` each."""
    return [
        log_trial(rec, record, f"{entity_prefix.strip('/')}/trial_{record.trial}", colors)
        for record in records
    ]


def _log_robots(rec: Any, record: TrialRecord, prefix: str, palette: Mapping[str, RGB]) -> None:
    """Robots as points moving along the time line, heading arrows, and each robot's whole path."""
    import rerun as rr

    poses = np.asarray(record.poses, dtype=float)
    times = np.asarray(record.times, dtype=float)
    n_steps = len(times)
    n_robots = len(record.robot_types)
    if poses.shape[:2] != (n_steps, n_robots) and n_steps:
        raise DataError(
            f"trial {record.task}/{record.trial}: poses have shape {poses.shape}, "
            f"expected ({n_steps}, {n_robots}, 3)"
        )
    colours = colors_for(record.robot_types, palette)
    names = robot_names(record)
    entity = f"{prefix}/map/robots"
    # Static look (colour, label, size); only the positions move.
    rec.log(
        entity,
        rr.Points2D.from_fields(colors=colours, labels=names, radii=ROBOT_RADIUS_M, show_labels=True),
        static=True,
    )
    if n_steps == 0 or n_robots == 0:
        return
    time_column = rr.TimeColumn(TRIAL_TIME, duration=times)
    rec.send_columns(
        entity,
        indexes=[time_column],
        columns=rr.Points2D.columns(positions=poses[:, :, :2].reshape(-1, 2)).partition([n_robots] * n_steps),
    )
    yaw = poses[:, :, 2]
    vectors = np.stack([np.cos(yaw), np.sin(yaw)], axis=-1) * HEADING_M
    heading = f"{prefix}/map/headings"
    rec.log(heading, rr.Arrows2D.from_fields(colors=colours), static=True)
    rec.send_columns(
        heading,
        indexes=[time_column],
        columns=rr.Arrows2D.columns(
            origins=poses[:, :, :2].reshape(-1, 2), vectors=vectors.reshape(-1, 2)
        ).partition([n_robots] * n_steps),
    )
    strips = [poses[:, r, :2] for r in range(n_robots)]
    rec.log(
        f"{prefix}/map/paths",
        rr.LineStrips2D(strips, colors=colours, radii=0.02, labels=names, show_labels=False),
        static=True,
    )


def block_states(record: TrialRecord) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(time, still-present mask, revealed mask) at the start and after every found/picked event."""
    n_blocks = len(record.blocks)
    present = np.ones(n_blocks, dtype=bool)
    revealed = np.array([not block.hidden for block in record.blocks], dtype=bool)
    states = [(float(record.times[0]) if len(record.times) else 0.0, present.copy(), revealed.copy())]
    for event in sorted(record.events, key=lambda e: e.time_s):
        match = _BLOCK_REF.search(event.detail)
        if event.kind not in ("found", "picked") or match is None or int(match.group(1)) >= n_blocks:
            continue
        index = int(match.group(1))
        revealed[index] = True
        if event.kind == "picked":
            present[index] = False
        states.append((float(event.time_s), present.copy(), revealed.copy()))
    return states


def _log_blocks(rec: Any, record: TrialRecord, prefix: str) -> None:
    """Blocks where they lie; hidden ones dim until found, picked ones vanish at the pick."""
    import rerun as rr

    if not record.blocks:
        return
    xy = np.array([[block.x, block.y] for block in record.blocks], dtype=float)
    kinds = [block.kind for block in record.blocks]
    entity = f"{prefix}/map/blocks"
    for time_s, present, revealed in block_states(record):
        colours = [
            BLOCK_RGB.get(kind, HIDDEN_BLOCK_RGB) if shown else HIDDEN_BLOCK_RGB
            for kind, shown in zip(kinds, revealed, strict=True)
        ]
        labels = [
            f"{i} {kind}" + ("" if shown else " (hidden)")
            for i, (kind, shown) in enumerate(zip(kinds, revealed, strict=True))
        ]
        keep = np.flatnonzero(present)
        rec.set_time(TRIAL_TIME, duration=time_s)
        rec.log(
            entity,
            rr.Points2D(
                xy[keep], colors=[colours[i] for i in keep], labels=[labels[i] for i in keep], radii=0.2
            ),
        )
    rec.reset_time()


def _log_coverage(rec: Any, record: TrialRecord, prefix: str) -> None:
    """Share of the region seen, as a line over the trial's time."""
    import rerun as rr

    coverage = np.asarray(record.coverage, dtype=float)
    entity = f"{prefix}/coverage"
    # One colour per curve in the recording, so trials of different teams never share one.
    counter = _SERIES.setdefault(rec, [0])
    color = PALETTE[counter[0] % len(PALETTE)]
    counter[0] += 1
    rec.log(entity, rr.SeriesLines(names=_trial_name(prefix), colors=[color], widths=2.0), static=True)
    if len(coverage) == 0:
        return
    if len(coverage) != len(record.times):
        raise DataError(
            f"trial {record.task}/{record.trial}: coverage has {len(coverage)} values for "
            f"{len(record.times)} time steps"
        )
    rec.send_columns(
        entity,
        indexes=[rr.TimeColumn(TRIAL_TIME, duration=record.times)],
        columns=rr.Scalars.columns(scalars=coverage),
    )


def _log_events(rec: Any, record: TrialRecord, prefix: str) -> None:
    """The trial's events as a text log on its time line (warnings for failures and retries)."""
    import rerun as rr

    names = robot_names(record)
    entity = f"{prefix}/events"
    for event in sorted(record.events, key=lambda e: e.time_s):
        who = names[event.robot] if 0 <= event.robot < len(names) else "team"
        text = f"{_trial_name(prefix)} · {who}: {event.kind}" + (f" ({event.detail})" if event.detail else "")
        level = "WARN" if event.kind in WARN_KINDS else "INFO"
        rec.set_time(TRIAL_TIME, duration=float(event.time_s))
        rec.log(entity, rr.TextLog(text, level=level))
    rec.reset_time()


def trial_markdown(record: TrialRecord) -> str:
    """A short markdown summary of the trial (what, who, outcome)."""
    outcome = (
        f"completed in **{record.completion_s:.1f} s**"
        if record.completed
        else f"**not completed** ({record.failure or 'no reason recorded'})"
    )
    counts: dict[str, int] = {}
    for name in record.robot_types:
        counts[name] = counts.get(name, 0) + 1
    team = ", ".join(f"{n} x {name}" for name, n in counts.items()) or "nobody"
    return "\n".join(
        [
            f"### {record.task} ({record.kind}), team {team_text(record)}, trial {record.trial}",
            f"- team: {team}",
            f"- seed: {record.seed}",
            f"- outcome: {outcome}",
            f"- region: {record.region_m[0]:g} x {record.region_m[1]:g} m, {len(record.blocks)} block(s),"
            f" {len(record.events)} event(s)",
        ]
    )


def trial_blueprint(
    prefixes: Sequence[str],
    *,
    title: str = "trials",
    with_mcap: bool = True,
    region_m: tuple[float, float] = (6.0, 6.0),
    speed: float = 4.0,
) -> Any:
    """Trials side by side: a map each, coverage curves together, events, summary (+ the MCAP in 3-D)."""
    import rerun.blueprint as rrb

    width, height = region_m
    bounds = rrb.VisualBounds2D(x_range=[-0.5, width + 0.5], y_range=[-height - 0.5, 0.5])
    maps = [
        rrb.Spatial2DView(origin=p, contents=f"{p}/map/**", name=_trial_name(p), visual_bounds=bounds)
        for p in prefixes
    ]
    coverage = rrb.TimeSeriesView(
        origin="/", contents=[f"{p}/coverage" for p in prefixes], name="coverage (share of the region seen)"
    )
    events = rrb.TextLogView(origin="/", contents=[f"{p}/events" for p in prefixes], name="events")
    summaries = rrb.Tabs(
        *[rrb.TextDocumentView(origin=f"{p}/summary", name=_trial_name(p)) for p in prefixes], name="summary"
    )
    tabs: list[rrb.Container | rrb.View] = [
        rrb.Horizontal(
            rrb.Grid(*maps), rrb.Vertical(summaries, coverage, events), column_shares=[3, 2], name=title
        )
    ]
    if with_mcap:
        tabs.append(
            rrb.Grid(
                *[rrb.Spatial3DView(origin=f"{p}/mcap", name=f"{_trial_name(p)} (MCAP)") for p in prefixes],
                name="MCAP as imported (3-D)",
            )
        )
    return rrb.Blueprint(
        rrb.Tabs(*tabs),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=TRIAL_TIME, play_state="playing", loop_mode="all", playback_speed=speed),
    )


def _trial_name(prefix: str) -> str:
    """'task/team/trial_2' -> 'trial 2'; 'trials/task/team/2' -> 'task team #2'."""
    parts = prefix.strip("/").split("/")
    if parts[-1].isdigit():
        return " ".join(p for p in parts[-3:-1] if p != "trials") + f" #{parts[-1]}"
    return parts[-1].replace("_", " ")
