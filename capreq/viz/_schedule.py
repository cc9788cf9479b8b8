"""The plan's schedule in rerun: planned work, thresholds and executed intervals per task, events, summary."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from capreq.errors import DataError
from capreq.viz._plan_scene import MISSION_TIME, PlanScene, team_labels
from capreq.viz._style import LATE_RGB, ON_TIME_RGB, REGION_RGB, THRESHOLD_RGB, markdown_table


def schedule_row_height(scene: PlanScene) -> float:
    """Seconds per task row, so the 1:1 chart of M rows over the mission is about 2:1 wide."""
    return schedule_end(scene) / (2.0 * max(len(scene.tasks), 1))


def schedule_end(scene: PlanScene) -> float:
    """The last time the chart shows: the makespan or the last arrival, planned or executed."""
    legs = [leg.arrive_s for a in [*scene.agents, *(scene.executed_agents or [])] for leg in a.legs]
    return float(max([scene.makespan, *legs, 1.0]))


def schedule_bounds(scene: PlanScene) -> tuple[list[float], list[float]]:
    """The chart's x and y ranges: room on the left for the task names, on the right for the verdicts."""
    end, row_h = schedule_end(scene), schedule_row_height(scene)
    return [-0.3 * end, 1.25 * end], [-0.7 * row_h, (len(scene.tasks) - 0.3) * row_h]


def log_schedule(rec: Any, scene: PlanScene, execution: pd.DataFrame | None, entity: str) -> None:
    """A Gantt chart (x = seconds, one row per task): planned work above, execution below.

    Each row holds the planned interval (grey, upper half), the executed one (green within its
    threshold, red over; lower half), a tick where the threshold ends, and the verdict ("90 of
    100 s") right of both; the task names stand left of the zero line, so no text covers a bar.
    """
    import rerun as rr

    row_h, end = schedule_row_height(scene), schedule_end(scene)
    rows = np.arange(len(scene.tasks), dtype=float) * row_h
    work = planned_work(scene)
    planned = np.isfinite(scene.start_times)
    names = np.asarray(scene.tasks)
    rec.log(
        f"{entity}/tasks",
        rr.Points2D(
            np.column_stack([np.full(len(rows), -0.15 * end), rows]),
            radii=0.0,
            labels=list(names),
            show_labels=True,
        ),
        static=True,
    )
    rec.log(
        f"{entity}/planned",
        rr.Boxes2D(
            mins=np.column_stack([scene.start_times[planned], rows[planned] - 0.4 * row_h]),
            sizes=np.column_stack([work[planned], np.full(planned.sum(), 0.35 * row_h)]),
            colors=[REGION_RGB],
            radii=-2.5,  # outlines in screen points: the bar reads at any zoom
            labels=[f"{t} planned" for t in names[planned]],
            show_labels=False,
        ),
        static=True,
    )
    if execution is None or not len(execution):
        return
    _log_executed(rec, execution_by_task(execution, scene.tasks), rows, row_h, end, entity)


def _log_executed(
    rec: Any, table: pd.DataFrame, rows: np.ndarray, row_h: float, end: float, entity: str
) -> None:
    """The executed intervals, their threshold ticks and verdicts (see log_schedule)."""
    import rerun as rr

    met = table["met"].to_numpy(dtype=bool)
    y = rows[table.index.to_numpy()]
    start = table["start_s"].to_numpy(dtype=float)
    duration = (table["finish_s"] - table["start_s"]).to_numpy(dtype=float)
    threshold = table["threshold_s"].to_numpy(dtype=float)
    rec.log(
        f"{entity}/threshold",
        rr.LineStrips2D(
            [
                [[s + t, yy - 0.02 * row_h], [s + t, yy + 0.42 * row_h]]
                for s, t, yy in zip(start, threshold, y, strict=True)
            ],
            colors=[THRESHOLD_RGB],
            radii=-1.5,
            labels=[f"{t} threshold" for t in table["task"]],
            show_labels=False,
        ),
        static=True,
    )
    rec.log(
        f"{entity}/executed",
        rr.Boxes2D(
            mins=np.column_stack([start, y + 0.05 * row_h]),
            sizes=np.column_stack([duration, np.full(len(table), 0.35 * row_h)]),
            colors=[ON_TIME_RGB if ok else LATE_RGB for ok in met],
            radii=-2.5,
            labels=[f"{t} executed" for t in table["task"]],
            show_labels=False,
        ),
        static=True,
    )
    right = np.maximum(start + duration, start + threshold) + 0.12 * end
    rec.log(
        f"{entity}/verdicts",
        rr.Points2D(
            np.column_stack([right, y + 0.22 * row_h]),  # beside the executed bar, clear of the next row
            radii=0.0,
            labels=[f"{d:.0f} of {th:.0f} s" for d, th in zip(duration, threshold, strict=True)],
            show_labels=True,
            colors=[ON_TIME_RGB if ok else LATE_RGB for ok in met],
        ),
        static=True,
    )


def planned_work(scene: PlanScene) -> np.ndarray:
    """(M,) planned time at each task: from its start until its last agent leaves."""
    work = np.zeros(len(scene.tasks))
    for agent in scene.agents:
        for before, after in zip(agent.legs[:-1], agent.legs[1:], strict=True):
            task = before.dst
            if task < len(work) and np.isfinite(scene.start_times[task]):
                work[task] = max(work[task], after.depart_s - scene.start_times[task])
    return work


def execution_by_task(execution: pd.DataFrame, tasks: Sequence[str]) -> pd.DataFrame:
    """The execution table indexed by task position, with its columns checked."""
    needed = ["task", "start_s", "finish_s", "threshold_s", "met"]
    missing = [c for c in needed if c not in execution.columns]
    if missing:
        raise DataError(f"execution table: missing column(s) {missing}")
    unknown = sorted(set(execution["task"]) - set(tasks))
    if unknown:
        raise DataError(f"execution table: unknown task(s) {unknown}")
    order = {t: i for i, t in enumerate(tasks)}
    return execution.set_index(execution["task"].map(order)).sort_index()


def log_plan_events(rec: Any, scene: PlanScene, execution: pd.DataFrame | None, entity: str) -> None:
    """Arrivals and task starts as planned ([plan]) and as executed ([run]), with each executed
    task's duration against its threshold, as a text log on the mission time line."""
    import rerun as rr

    events = _arrivals(scene, scene.agents, "[plan]")
    events += [
        (float(scene.start_times[i]), "INFO", f"[plan] {task} starts")
        for i, task in enumerate(scene.tasks)
        if np.isfinite(scene.start_times[i])
    ]
    if execution is not None and len(execution):
        events += _arrivals(scene, scene.executed_agents or [], "[run]")
        for _, row in execution_by_task(execution, scene.tasks).iterrows():
            verdict = "within" if bool(row["met"]) else "OVER"
            events.append((float(row["start_s"]), "INFO", f"[run] {row['task']} starts"))
            events.append(
                (
                    float(row["finish_s"]),
                    "INFO" if bool(row["met"]) else "WARN",
                    f"[run] {row['task']} finished after {row['finish_s'] - row['start_s']:.1f} s, "
                    f"{verdict} its {row['threshold_s']:.0f} s threshold",
                )
            )
    for time_s, level, text in sorted(events):
        # whole tenths: the viewer prints a duration to the nanosecond ("+44.721 36…" for 44.72136 s)
        rec.set_time(MISSION_TIME, duration=round(time_s, 1))
        rec.log(entity, rr.TextLog(text, level=level))
    rec.reset_time()


def _arrivals(scene: PlanScene, agents: Sequence[Any], tag: str) -> list[tuple[float, str, str]]:
    """(time, level, text) of every arrival of these agents at a task or back at the depot."""
    events = []
    for agent in agents:
        for leg in agent.legs:
            where = scene.node_names[leg.dst] if leg.dst < len(scene.tasks) else "the depot"
            events.append((leg.arrive_s, "INFO", f"{tag} {agent.name} arrives at {where}"))
    return events


def plan_markdown(scene: PlanScene, execution: pd.DataFrame | None = None) -> str:
    """Teams, routes and (when executed) each task's duration against its threshold."""
    parts = [
        f"### Plan{': ' + scene.title if scene.title else ''}",
        f"- mission (planned makespan): **{scene.makespan:.1f} s**, {len(scene.agents)} agent(s)",
        markdown_table(
            ["task", "team", "planned start (s)"],
            [
                [t, label.split(": ", 1)[1], scene.start_times[i]]
                for i, (t, label) in enumerate(zip(scene.tasks, team_labels(scene), strict=True))
            ],
        ),
        markdown_table(
            ["agent", "route"],
            [[a.name, " → ".join(scene.node_names[n] for n in a.nodes)] for a in scene.agents],
        ),
    ]
    if execution is not None and len(execution):
        table = execution_by_task(execution, scene.tasks)
        parts.append("### Executed")
        parts.append(
            markdown_table(
                ["task", "start (s)", "finish (s)", "duration (s)", "threshold (s)", "met"],
                [
                    [
                        r.task,
                        r.start_s,
                        r.finish_s,
                        r.finish_s - r.start_s,
                        r.threshold_s,
                        "yes" if r.met else "NO",
                    ]
                    for r in table.itertuples()
                ],
            )
        )
    return "\n\n".join(parts)
