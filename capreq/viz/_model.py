"""The learned model in rerun: A and b as tensors and bar charts, the teams per task against the boundary."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from capreq.errors import DataError
from capreq.model import CapabilityModel
from capreq.viz._style import BOUNDARY_RGB, label_colors, lighter, markdown_table

TEAM_SIZE_AXIS = "team size"  # the y axis of a task that needs a single capability


@dataclass(frozen=True)
class TaskPlot:
    """What one task's plot shows: axes, team positions, labels, predictions and the boundary."""

    task: str
    x_name: str
    y_name: str
    xy: np.ndarray  # (n, 2)
    team_ids: list[str]
    valid: np.ndarray  # (n,) bool label
    predicted: np.ndarray  # (n,) bool model prediction
    boundary: np.ndarray  # (k, 2) polyline: the learned threshold(s) in this plane


def main_capabilities(model: CapabilityModel, task_idx: int) -> list[int]:
    """The task's capabilities by requirement, largest first (ties in model order); at most two."""
    need = model.b[:, task_idx]
    order = sorted(np.flatnonzero(need > model.tol), key=lambda c: (-need[c], c))
    return [int(c) for c in order[:2]]


def task_plot(
    model: CapabilityModel, task: str, teams: np.ndarray, valid: np.ndarray, team_ids: list[str]
) -> TaskPlot:
    """Place a task's teams at their total capability on its two main capabilities."""
    m = int(model.task_index([task])[0])
    teams = np.asarray(teams, dtype=float).reshape(-1, len(model.agent_types))
    totals = model.team_capability(teams)
    caps = main_capabilities(model, m)
    predicted = model.predict(teams, [m] * len(teams)) if len(teams) else np.zeros(0, dtype=bool)
    columns = [totals[:, c] for c in caps]
    names = [model.capabilities[c] for c in caps]
    thresholds = [float(model.b[c, m]) for c in caps]
    while len(columns) < 2:  # one (or no) required capability: the other axis is the team size
        columns.append(teams.sum(axis=1))
        names.append(TEAM_SIZE_AXIS)
        thresholds.append(np.nan)
    xy = np.column_stack(columns) if len(teams) else np.zeros((0, 2))
    return TaskPlot(
        task,
        names[0],
        names[1],
        xy,
        list(team_ids),
        np.asarray(valid, dtype=bool),
        np.asarray(predicted, dtype=bool),
        _boundary(xy, *thresholds),
    )


def _boundary(xy: np.ndarray, bx: float, by: float) -> np.ndarray:
    """The corner {x >= bx, y >= by} drawn as a polyline reaching past the plotted teams."""
    x_hi = max(float(xy[:, 0].max()) if len(xy) else 0.0, bx if np.isfinite(bx) else 0.0) + 1.0
    y_hi = max(float(xy[:, 1].max()) if len(xy) else 0.0, by if np.isfinite(by) else 0.0) + 1.0
    if not np.isfinite(bx):
        bx = 0.0
    if not np.isfinite(by):  # only x is required: a vertical line
        return np.array([[bx, 0.0], [bx, y_hi]])
    return np.array([[bx, y_hi], [bx, by], [x_hi, by]])


def teams_from_labels(model: CapabilityModel, labels: pd.DataFrame) -> dict[str, tuple]:
    """Per task: (teams (n,K), valid (n,), team ids) from a labels table (task, team_id, counts, valid)."""
    needed = ["task", "valid", *model.agent_types]
    missing = [c for c in needed if c not in labels.columns]
    if missing:
        raise DataError(f"labels: missing column(s) {missing}")
    unknown = sorted(set(labels["task"]) - set(model.tasks))
    if unknown:
        raise DataError(f"labels: task(s) {unknown} are not in the model; known: {list(model.tasks)}")
    out = {}
    for task, group in labels.groupby("task", sort=False):
        counts = group[list(model.agent_types)].to_numpy(dtype=float)
        ids = (
            group["team_id"].astype(str).tolist()
            if "team_id" in group
            else ["-".join(str(int(v)) for v in row) for row in counts]
        )
        out[str(task)] = (counts, group["valid"].to_numpy(dtype=bool), ids)
    return out


def error_rows(plots: list[TaskPlot]) -> list[list[object]]:
    """Per task: teams, valid, predicted valid, false accepts, false rejects, error share."""
    rows = []
    for plot in plots:
        false_accept = int(np.sum(plot.predicted & ~plot.valid))
        false_reject = int(np.sum(~plot.predicted & plot.valid))
        n = len(plot.valid)
        rows.append(
            [
                plot.task,
                n,
                int(plot.valid.sum()),
                int(plot.predicted.sum()),
                false_accept,
                false_reject,
                (false_accept + false_reject) / n if n else float("nan"),
            ]
        )
    return rows


ERROR_HEADER = ["task", "teams", "valid", "predicted valid", "false accepts", "false rejects", "error"]


def model_markdown(
    model: CapabilityModel, plots: list[TaskPlot], label_table: pd.DataFrame | None = None
) -> str:
    """A^T and b^T as tables (as in the paper), then the per-task errors and the label table."""
    parts = [
        "### Learned agent capabilities A^T",
        markdown_table(
            ["agent type", *model.capabilities],
            [[a, *model.A[:, k]] for k, a in enumerate(model.agent_types)],
        ),
        "### Learned task requirements b^T",
        markdown_table(
            ["task", *model.capabilities], [[t, *model.b[:, m]] for m, t in enumerate(model.tasks)]
        ),
    ]
    parts += _shape_parts(model)
    if plots:
        parts += ["### Prediction against the labels", markdown_table(ERROR_HEADER, error_rows(plots))]
        parts += [
            f"- {p.task}: x = total {p.x_name}, y = {'' if p.y_name == TEAM_SIZE_AXIS else 'total '}"
            f"{p.y_name}; inner dot = label, halo = prediction (green valid, red invalid)"
            for p in plots
        ]
    if label_table is not None and len(label_table):
        parts += [
            "### Label table",
            markdown_table(list(label_table.columns), label_table.itertuples(index=False)),
        ]
    return "\n\n".join(parts)


def _shape_parts(model: CapabilityModel) -> list[str]:
    """A level model's weights per (capability, type), and an inferred pattern beside the given one."""
    parts = []
    if model.levels is not None:
        levels = range(1, model.levels.shape[2] + 1)
        rows = [
            [cap, agent, *model.levels[c, k]]
            for c, cap in enumerate(model.capabilities)
            for k, agent in enumerate(model.agent_types)
            if model.A[c, k] > model.tol
        ]
        parts += [
            "### Level weights (what the j-th agent adds; the last one repeats)",
            markdown_table(["capability", "agent type", *(f"j={j}" for j in levels)], rows),
        ]
    pattern = model.meta.get("pattern")
    if isinstance(pattern, dict) and {"given", "learned"} <= set(pattern):
        for title, part in (("given", pattern["given"]), ("inferred", pattern["learned"])):
            rows = [[cap, ", ".join(types) or "-"] for cap, types in part["capability_mask"].items()]
            parts += [
                f"### Pattern {title}: which types hold each capability",
                markdown_table(["capability", "agent types"], rows),
            ]
    return parts


def log_model(
    rec: Any,
    model: CapabilityModel,
    labels: pd.DataFrame | None = None,
    *,
    entity_prefix: str = "model",
    label_table: pd.DataFrame | None = None,
) -> list[TaskPlot]:
    """Log A, b, the teams of every labelled task against the learned boundary, and the errors.

    A and b go in as tensors and as one bar chart per capability; with `labels`, every task gets a
    plane of its teams placed at their total capability on the task's (at most two) main required
    capabilities, coloured by label and ringed by the model's prediction, with the learned
    threshold drawn in; a markdown document holds the tables.

    Parameters
    ----------
    rec : rerun.RecordingStream
        The stream to log into (see `save_recording`).
    model : CapabilityModel
        The learned model.
    labels : DataFrame, optional
        A labels table: task, valid, one count column per agent type, optionally team_id.
    entity_prefix : str, default "model"
        Where under the recording the model goes ("model/A", "model/teams/<task>", ...).
    label_table : DataFrame, optional
        The learn stage's label_table.parquet, shown in the tables document.

    Returns
    -------
    list of TaskPlot
        One per labelled task (none without `labels`), for `model_blueprint`.

    Raises
    ------
    DataError
        When `labels` misses a column or names a task the model lacks.

    Examples
    --------
    One capability a scout holds once; the task needs two:

    >>> import tempfile
    >>> from pathlib import Path
    >>> import pandas as pd
    >>> from capreq.model import CapabilityModel
    >>> from capreq.viz import save_recording
    >>> model = CapabilityModel(("scout",), ("P",), ("look",), [[1.0]], [[2.0]])
    >>> labels = pd.DataFrame({"task": ["look"] * 3, "scout": [1, 2, 3], "valid": [False, True, True]})
    >>> logged = []
    >>> def build(rec):
    ...     logged.extend(log_model(rec, model, labels))
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = save_recording(Path(tmp) / "model.rrd", build)
    >>> plot = logged[0]
    >>> plot.task, plot.x_name, plot.y_name, plot.predicted.tolist()
    ('look', 'P', 'team size', [False, True, True])
    """
    import rerun as rr

    prefix = entity_prefix.strip("/")
    rec.log(f"{prefix}/A", rr.Tensor(model.A, dim_names=["capability", "agent_type"]), static=True)
    rec.log(f"{prefix}/b", rr.Tensor(model.b, dim_names=["capability", "task"]), static=True)
    for c, cap in enumerate(model.capabilities):
        rec.log(f"{prefix}/capabilities/{_safe(cap)}", rr.BarChart(model.A[c]), static=True)
        rec.log(f"{prefix}/requirements/{_safe(cap)}", rr.BarChart(model.b[c]), static=True)
    if model.levels is not None:  # a level model: each type's curve as its level weights
        rec.log(
            f"{prefix}/levels",
            rr.Tensor(model.levels, dim_names=["capability", "agent_type", "level"]),
            static=True,
        )
        for c, k in zip(*np.nonzero(model.tol < model.A), strict=True):
            entity = f"{prefix}/level_weights/{_safe(model.capabilities[c])}/{_safe(model.agent_types[k])}"
            rec.log(entity, rr.BarChart(model.levels[c, k]), static=True)
    plots = []
    if labels is not None:
        for task, (teams, valid, ids) in teams_from_labels(model, labels).items():
            plots.append(task_plot(model, task, teams, valid, ids))
            _log_task_plot(rec, plots[-1], f"{prefix}/teams/{_safe(task)}")
        rec.log(
            f"{prefix}/errors",
            rr.BarChart(np.array([row[-1] for row in error_rows(plots)], dtype=float)),
            static=True,
        )
    rec.log(
        f"{prefix}/tables",
        rr.TextDocument(model_markdown(model, plots, label_table), media_type="text/markdown"),
        static=True,
    )
    return plots


PLOT_SIZE = 10.0  # both axes of a task plot are stretched to this length, whatever their units


def _log_task_plot(rec: Any, plot: TaskPlot, entity: str) -> None:
    """One task's plane: halo = prediction, dot = label, the boundary and two labelled axes."""
    import rerun as rr

    plane = f"{entity}/plane"
    # Values stay in capability units; the plane's transform stretches each axis to PLOT_SIZE (a
    # capability total near 1 and a team size of 4 then read equally well) and puts y up.
    scale_x, scale_y = plot_scale(plot)
    rec.log(plane, rr.Transform3D(scale=[scale_x, -scale_y, 1.0]), static=True)
    # Negative radii are screen points, so the dots keep their size under the stretch.
    rec.log(
        f"{plane}/by_prediction",
        rr.Points2D(
            plot.xy,
            colors=[lighter(tuple(c)) for c in label_colors(plot.predicted)],
            radii=-9.0,
            labels=plot.team_ids,
            show_labels=False,
            draw_order=10.0,
        ),
        static=True,
    )
    rec.log(
        f"{plane}/by_label",
        rr.Points2D(
            plot.xy,
            colors=label_colors(plot.valid),
            radii=-5.0,
            labels=plot.team_ids,
            show_labels=False,
            draw_order=20.0,
        ),
        static=True,
    )
    rec.log(
        f"{plane}/boundary",
        rr.LineStrips2D(
            [plot.boundary],
            colors=[BOUNDARY_RGB],
            radii=-1.5,
            labels=["learned boundary"],
            show_labels=False,
            draw_order=30.0,
        ),
        static=True,
    )
    _log_axes(rec, plot, plane)


def _log_axes(rec: Any, plot: TaskPlot, plane: str) -> None:
    """Both axes with tick marks, tick values and the axis names, all inside the view's bounds.

    A 2-D view has no axes of its own, so a scatter plot without these shows dots on a blank plane.
    """
    import rerun as rr

    x_hi, y_hi = (float(v) for v in _extent(plot))
    x_ticks, y_ticks = nice_ticks(x_hi), nice_ticks(y_hi)
    # tick lengths and label offsets in capability units, so they look alike after the stretch
    dx, dy = 0.02 * x_hi, 0.02 * y_hi
    strips = [[[0.0, 0.0], [x_hi, 0.0]], [[0.0, 0.0], [0.0, y_hi]]]
    strips += [[[t, 0.0], [t, -dy]] for t in x_ticks] + [[[0.0, t], [-dx, t]] for t in y_ticks]
    rec.log(f"{plane}/axes", rr.LineStrips2D(strips, colors=[(160, 160, 160)], radii=-0.75), static=True)
    rec.log(
        f"{plane}/ticks",
        rr.Points2D(
            [[t, -3.0 * dy] for t in x_ticks] + [[-4.0 * dx, t] for t in y_ticks],
            radii=0.0,
            labels=[_tick(t) for t in x_ticks] + [_tick(t) for t in y_ticks],
            show_labels=True,
            colors=[(90, 90, 90)],
        ),
        static=True,
    )
    rec.log(
        f"{plane}/axis_names",
        rr.Points2D(
            [[0.5 * x_hi, -6.0 * dy], [0.12 * x_hi, 1.06 * y_hi]],
            radii=0.0,
            labels=[f"{plot.x_name} →", f"↑ {plot.y_name}"],
            show_labels=True,
            colors=[(40, 40, 40)],
        ),
        static=True,
    )


def nice_ticks(high: float, count: int = 4) -> list[float]:
    """Round tick values from 0 to `high` (steps of 1, 2 or 5 times a power of ten), about `count`.

    >>> nice_ticks(2.0), nice_ticks(0.47), nice_ticks(4.0)
    ([0.0, 0.5, 1.0, 1.5, 2.0], [0.0, 0.2, 0.4], [0.0, 1.0, 2.0, 3.0, 4.0])
    """
    if not high > 0:
        return [0.0]
    raw = high / count
    power = 10.0 ** np.floor(np.log10(raw))
    step = next(m * power for m in (1.0, 2.0, 5.0, 10.0) if m * power >= raw)
    return [round(float(v), 10) for v in np.arange(0.0, high + 1e-9 * high, step)]


def _tick(value: float) -> str:
    """A tick value as short as it reads: 0, 0.5, 2."""
    return f"{value:.3g}"


def _extent(plot: TaskPlot) -> np.ndarray:
    """(x_max, y_max) over the teams and the boundary."""
    points = np.vstack([plot.boundary, plot.xy]) if len(plot.xy) else plot.boundary
    return np.maximum(points.max(axis=0), 1e-9)


def plot_scale(plot: TaskPlot) -> tuple[float, float]:
    """Display units per capability unit on x and y (each axis spans PLOT_SIZE)."""
    x_hi, y_hi = (float(v) for v in _extent(plot))
    return PLOT_SIZE / x_hi, PLOT_SIZE / y_hi


def plot_bounds(plot: TaskPlot) -> tuple[list[float], list[float]]:
    """The view's x and y ranges (display units, y down) that frame the axes, ticks and names.

    The left and bottom margins are wider: the tick values and the x axis's name sit there.
    """
    pad = 0.08 * PLOT_SIZE
    return [-2.5 * pad, PLOT_SIZE + pad], [-PLOT_SIZE - 1.5 * pad, 3.5 * pad]


def _safe(name: str) -> str:
    """An entity-path-safe name (rerun splits on '/' and dislikes spaces in paths)."""
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name)


def errors_title(plots: list[TaskPlot]) -> str:
    """The error chart's title; it says so when every error is zero (the chart then shows no bars)."""
    errors = [row[-1] for row in error_rows(plots)]
    if errors and all(e == 0 for e in errors):
        return "error per task: all 0 (every labelled team predicted right)"
    return f"error share per task ({', '.join(p.task for p in plots)})"


def model_blueprint(
    model: CapabilityModel,
    plots: list[TaskPlot],
    entity_prefix: str = "model",
    extra_tabs: Sequence[Any] = (),
) -> Any:
    """Tabs: teams per task with the tables; A and b as tensors; A and b per capability as bars; extras."""
    import rerun.blueprint as rrb

    prefix = entity_prefix.strip("/")
    task_views = [
        rrb.Spatial2DView(
            origin=f"{prefix}/teams/{_safe(p.task)}",
            name=f"{p.task}: {p.x_name} vs {p.y_name}",
            visual_bounds=rrb.VisualBounds2D(x_range=plot_bounds(p)[0], y_range=plot_bounds(p)[1]),
        )
        for p in plots
    ]
    tables = rrb.TextDocumentView(origin=f"{prefix}/tables", name="A, b and errors")
    tabs: list[rrb.Container | rrb.View] = []
    if task_views:
        side = rrb.Vertical(
            tables, rrb.BarChartView(origin=f"{prefix}/errors", name=errors_title(plots)), row_shares=[3, 1]
        )
        tabs.append(rrb.Horizontal(rrb.Grid(*task_views), side, column_shares=[3, 2], name="teams"))
    else:
        tabs.append(tables)
    tabs.append(
        rrb.Horizontal(
            rrb.TensorView(origin=f"{prefix}/A", name="A (capability x agent type)"),
            rrb.TensorView(origin=f"{prefix}/b", name="b (capability x task)"),
            name="A and b",
        )
    )
    tabs.append(
        rrb.Grid(
            *[
                rrb.BarChartView(
                    origin=f"{prefix}/capabilities/{_safe(c)}",
                    name=f"A[{c}] over {', '.join(model.agent_types)}",
                )
                for c in model.capabilities
            ],
            name="A per capability",
        )
    )
    tabs.append(
        rrb.Grid(
            *[
                rrb.BarChartView(
                    origin=f"{prefix}/requirements/{_safe(c)}", name=f"b[{c}] over {', '.join(model.tasks)}"
                )
                for c in model.capabilities
            ],
            name="b per capability",
        )
    )
    tabs.extend(extra_tabs)  # e.g. the bootstrap's tab (capreq.viz.bootstrap_tab)
    return rrb.Blueprint(
        rrb.Tabs(*tabs),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed"),
    )
