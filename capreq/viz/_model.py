"""The learned model in rerun: A and b as tensors and bar charts, the teams per task against the boundary.

The scene data it logs (task plots, tables, scale and ticks) is computed in `_model_scene.py`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from capreq.model import CapabilityModel
from capreq.viz._model_scene import (
    TaskPlot,
    _extent,
    _safe,
    _tick,
    error_rows,
    errors_title,
    model_markdown,
    nice_ticks,
    plot_bounds,
    plot_scale,
    task_plot,
    teams_from_labels,
)
from capreq.viz._style import BOUNDARY_RGB, label_colors, lighter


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
