"""The learned model's scene data: each task's teams placed against the learned boundary, the tables.

What the rerun view of the model (`_model.py`) and the figures (`_figures.py`) draw, computed
without a drawing stack: the task plots, their errors, the markdown of A, b and the errors, and
the plots' scale, bounds and ticks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from capreq.errors import DataError
from capreq.model import CapabilityModel
from capreq.viz._style import markdown_table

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


PLOT_SIZE = 10.0  # both axes of a task plot are stretched to this length, whatever their units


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
