"""Active rounds in rerun: per task, the teams each round asked and how the told and implied region grew."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from capreq.errors import DataError
from capreq.model import CapabilityModel
from capreq.viz._model import _log_axes
from capreq.viz._model_scene import TaskPlot, _safe, plot_bounds, plot_scale, task_plot
from capreq.viz._style import BOUNDARY_RGB, label_colors, lighter, markdown_table

ROUND_TIMELINE = "round"
ROUND_COLUMNS = ("round", "task", "team_id", "valid", "label")


def log_active_rounds(
    rec: Any, model: CapabilityModel, rounds: pd.DataFrame, *, entity_prefix: str = "active"
) -> list[TaskPlot]:
    """Log each round of active sampling on the `round` timeline, one plane per task.

    Every team is placed as in the model view (its total capability on the task's main required
    capabilities, under the learned `model`). At round r a task's plane shows the teams told so far
    (label colours), the teams their labels imply by then (lighter: the region no trial is needed
    for, which grows towards the boundary round by round) and, ringed, the teams round r asked; the
    learned boundary is drawn in. Per task, the told and implied counts are scalars on the timeline.

    Parameters
    ----------
    rec : rerun.RecordingStream
        The stream to log into (see `save_recording`).
    model : CapabilityModel
        The learned model (places the teams, draws the boundary).
    rounds : DataFrame
        The sample stage's active_rounds.parquet: round, task, team_id, one count column per agent
        type, valid, label ("told" in the round that asked it, "implied" in the round whose labels
        first implied it; round -1: implied before any).
    entity_prefix : str, default "active"

    Returns
    -------
    list of TaskPlot
        One per task with rounds (every told and implied team), for `rounds_blueprint`.

    Raises
    ------
    DataError
        When `rounds` misses a column or names a task the model lacks.
    """
    import rerun as rr

    missing = [c for c in (*ROUND_COLUMNS, *model.agent_types) if c not in rounds.columns]
    if missing:
        raise DataError(f"active rounds: missing column(s) {missing}")
    unknown = sorted(set(rounds["task"]) - set(model.tasks))
    if unknown:
        raise DataError(f"active rounds: task(s) {unknown} are not in the model; known: {list(model.tasks)}")
    prefix = entity_prefix.strip("/")
    plots = []
    last = int(rounds["round"].max()) if len(rounds) else -1
    for task, group in rounds.groupby("task", sort=False):
        teams = group[list(model.agent_types)].to_numpy(dtype=float)
        plot = task_plot(model, str(task), teams, group["valid"].to_numpy(bool), group["team_id"].tolist())
        plots.append(plot)
        _log_task_rounds(rec, plot, group, last, f"{prefix}/teams/{_safe(str(task))}")
    rec.reset_time()
    rec.log(
        f"{prefix}/summary", rr.TextDocument(rounds_markdown(rounds), media_type="text/markdown"), static=True
    )
    return plots


def _log_task_rounds(rec: Any, plot: TaskPlot, group: pd.DataFrame, last: int, entity: str) -> None:
    """One task's plane, static axes and boundary, then its known and asked teams round by round."""
    import rerun as rr

    plane = f"{entity}/plane"
    scale_x, scale_y = plot_scale(plot)
    rec.log(plane, rr.Transform3D(scale=[scale_x, -scale_y, 1.0]), static=True)
    rec.log(
        f"{plane}/boundary",
        rr.LineStrips2D([plot.boundary], colors=[BOUNDARY_RGB], radii=-1.5, draw_order=30.0),
        static=True,
    )
    _log_axes(rec, plot, plane)
    when = group["round"].to_numpy(int)
    told = group["label"].to_numpy() == "told"
    colors = label_colors(plot.valid)
    faded = np.array([lighter(tuple(c)) for c in colors], dtype=np.uint8).reshape(-1, 3)
    for r in range(last + 1):
        rec.set_time(ROUND_TIMELINE, sequence=r)
        known = when <= r
        rec.log(
            f"{plane}/implied",
            rr.Points2D(plot.xy[known & ~told], colors=faded[known & ~told], radii=-3.0, draw_order=10.0),
        )
        rec.log(
            f"{plane}/told",
            rr.Points2D(plot.xy[known & told], colors=colors[known & told], radii=-5.0, draw_order=20.0),
        )
        asked = told & (when == r)
        rec.log(
            f"{plane}/asked",
            rr.Points2D(
                plot.xy[asked],
                colors=[(255, 200, 0)],
                radii=-9.0,
                labels=[plot.team_ids[i] for i in np.flatnonzero(asked)],
                show_labels=False,
                draw_order=5.0,
            ),
        )
        rec.log(f"{entity}/counts/told", rr.Scalars(float(np.sum(known & told))))
        rec.log(f"{entity}/counts/implied", rr.Scalars(float(np.sum(known & ~told))))


def rounds_markdown(rounds: pd.DataFrame) -> str:
    """Per round: teams asked, told valid, teams newly implied (round -1: implied before any)."""
    rows = []
    for r, group in rounds.groupby("round", sort=True):
        told = group[group["label"] == "told"]
        implied = group[group["label"] == "implied"]
        rows.append([int(r), len(told), int(told["valid"].fillna(False).astype(bool).sum()), len(implied)])
    return "### Active rounds\n\n" + markdown_table(["round", "asked", "told valid", "newly implied"], rows)


def rounds_tab(plots: list[TaskPlot], entity_prefix: str = "active") -> Any:
    """A blueprint tab: each task's plane over the rounds, its counts, and the rounds' summary."""
    import rerun.blueprint as rrb

    prefix = entity_prefix.strip("/")
    views = []
    for p in plots:
        origin = f"{prefix}/teams/{_safe(p.task)}"
        bounds = plot_bounds(p)
        views.append(
            rrb.Vertical(
                rrb.Spatial2DView(
                    origin=f"{origin}/plane",
                    name=f"{p.task}: rounds",
                    visual_bounds=rrb.VisualBounds2D(x_range=bounds[0], y_range=bounds[1]),
                ),
                rrb.TimeSeriesView(origin=f"{origin}/counts", name=f"{p.task}: told, implied"),
                row_shares=[3, 1],
            )
        )
    summary = rrb.TextDocumentView(origin=f"{prefix}/summary", name="rounds")
    return rrb.Horizontal(rrb.Grid(*views), summary, column_shares=[3, 1], name="active rounds")
