"""The paper's figures from our artifacts (matplotlib, Agg, PNG): errors per case, A and b, the plan map."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from capreq.artifacts import EVALUATION_FILES, artifact_path
from capreq.errors import DataError
from capreq.io import read_json
from capreq.learn import masks_from_config
from capreq.model import CapabilityModel, has_model, load_model
from capreq.viz._bootstrap import bootstrap_figure
from capreq.viz._draw import _figure, _heatmap, _save
from capreq.viz._experiment import plan_inputs
from capreq.viz._levels import level_curves, pattern_figure_given_learned
from capreq.viz._model_scene import TEAM_SIZE_AXIS, task_plot, teams_from_labels
from capreq.viz._plan_scene import lane_offsets, map_extent, plan_scene, team_labels
from capreq.viz._style import mpl_color, series_color, type_colors

MODE_ORDER = ("entire", "random")


def error_groups(df: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """(legend label, rows) per training group, entire before random, then method and flip share.

    Each group's rows carry its `method` and `pattern_error` (filled in when the table lacks them).
    """
    missing = [c for c in ("case", "mode", "error") if c not in df.columns]
    if missing:
        raise DataError(f"evaluation table: missing column(s) {missing}")
    df = df.assign(
        method=df.get("method", "paper"),
        pattern_error=df.get("pattern_error", 0.0),
        pattern=df.get("pattern", "given"),
    )
    keys = df[["mode", "method", "pattern_error", "pattern"]].drop_duplicates().itertuples(index=False)
    order = sorted(
        keys, key=lambda k: (MODE_ORDER.index(k[0]) if k[0] in MODE_ORDER else 9, str(k[1]), k[3], k[2])
    )
    several_methods = df["method"].nunique() > 1
    groups = []
    for mode, method, share, pattern in order:
        rows = df[
            (df["mode"] == mode)
            & (df["method"] == method)
            & (df["pattern_error"] == share)
            & (df["pattern"] == pattern)
        ]
        label = mode.capitalize() + (f" ({method})" if several_methods else "")
        label += f", {share:.0%} pattern error" if share else ""
        label += {"unknown": ", pattern learned", "flipped": " repaired"}.get(pattern, "")
        groups.append((label, rows))
    return groups


def error_distribution(evaluation: pd.DataFrame, path: str | Path) -> Path:
    """Boxes of the prediction error (%) per case, one per training group (the paper's Fig. 4)."""
    groups = error_groups(evaluation)
    cases = sorted(int(c) for c in evaluation["case"].unique())
    width = 0.8 / max(len(groups), 1)
    fig = _figure(max(6.5, 0.9 * len(cases) + 2.5), 4.0)
    ax = fig.add_subplot()
    handles = []
    per_box: list[int] = []
    for g, (label, rows) in enumerate(groups):
        data = [100 * rows.loc[rows["case"] == c, "error"].dropna().to_numpy() for c in cases]
        positions = np.arange(len(cases)) + (g - (len(groups) - 1) / 2) * width
        keep = [i for i, d in enumerate(data) if len(d)]
        per_box += [len(data[i]) for i in keep]
        boxes = ax.boxplot(
            [data[i] for i in keep],
            positions=positions[keep],
            widths=0.85 * width,
            patch_artist=True,
            manage_ticks=False,
            flierprops={"markersize": 3},
        )
        first = rows.iloc[0]
        color = mpl_color(series_color(first["mode"], first["method"], first["pattern_error"]))
        for patch in boxes["boxes"]:
            patch.set_facecolor(color)
            patch.set_alpha(0.7)
        for median in boxes["medians"]:
            median.set_color("black")
        from matplotlib.patches import Patch

        handles.append(Patch(facecolor=color, alpha=0.7, label=label))
    ax.set_xticks(np.arange(len(cases)), [str(c) for c in cases])
    ax.set_xlabel("test case")
    ax.set_ylabel("prediction error on the entire space (%)")
    ax.set_title(f"Prediction error per case ({_box_count(per_box)} per box)")
    ax.grid(axis="y", alpha=0.3)
    ax.set_ylim(bottom=0)
    ax.legend(handles=handles, fontsize="small", loc="best")
    return _save(fig, path)


def _box_count(sizes: list[int]) -> str:
    """How many realisations a box holds: "2 realisations", or "1-3 realisations" when they differ."""
    low, high = (min(sizes), max(sizes)) if sizes else (0, 0)
    count = str(low) if low == high else f"{low}-{high}"
    return f"{count} realisation{'' if high == 1 else 's'}"


def model_heatmaps(
    model: CapabilityModel,
    path: str | Path,
    capability_mask: np.ndarray | None = None,
    requirement_mask: np.ndarray | None = None,
) -> Path:
    """Learned A^T (agent types x capabilities) and b^T (tasks x capabilities), the paper's Tables IV-V."""
    # Without the prior, call every entry the learner left at zero "fixed" (grey).
    cap_mask = np.abs(model.A) > model.tol if capability_mask is None else np.asarray(capability_mask, bool)
    req_mask = np.abs(model.b) > model.tol if requirement_mask is None else np.asarray(requirement_mask, bool)
    n_rows = max(len(model.agent_types), len(model.tasks))
    fig = _figure(4.0 + 1.6 * len(model.capabilities), 1.2 + 0.45 * n_rows)
    left, right = fig.subplots(1, 2)
    for ax, values, rows, mask, title in (
        (left, model.A.T, model.agent_types, cap_mask.T, "Learned agent capabilities $A^T$"),
        (right, model.b.T, model.tasks, req_mask.T, "Learned task requirements $b^T$"),
    ):
        image = _heatmap(ax, values, rows, model.capabilities, title, mask)
        fig.colorbar(image, ax=ax, shrink=0.85)
    fig.suptitle("grey: fixed at 0 by the sparsity prior", fontsize=9, color="0.35", y=0.02, va="bottom")
    return _save(fig, path)


def model_boundaries(model: CapabilityModel, labels: pd.DataFrame, path: str | Path) -> Path:
    """Per task the labelled teams at their total capability and the learned boundary (the paper's Fig. 3)."""
    plots = [task_plot(model, task, *data) for task, data in teams_from_labels(model, labels).items()]
    if not plots:
        raise DataError("labels: no labelled team to draw")
    cols = min(len(plots), 3)
    rows = -(-len(plots) // cols)
    fig = _figure(4.2 * cols, 3.6 * rows)
    axes = np.atleast_1d(fig.subplots(rows, cols)).ravel()
    for ax, plot in zip(axes, plots, strict=False):
        # Teams sharing a point are drawn once; the marker size says how many there are.
        keys = pd.DataFrame(
            {"x": plot.xy[:, 0], "y": plot.xy[:, 1], "valid": plot.valid, "predicted": plot.predicted}
        )
        groups = keys.groupby(["x", "y", "valid", "predicted"]).size().reset_index(name="n")
        for valid, marker_color in ((True, "tab:green"), (False, "tab:red")):
            sel = groups[groups["valid"] == valid]
            ring = np.where(sel["predicted"], "tab:green", "tab:red")
            ax.scatter(
                sel["x"],
                sel["y"],
                s=40 + 25 * (sel["n"] - 1),
                c=marker_color,
                edgecolors=ring,
                linewidths=2.2,
                zorder=3,
                label=f"labelled {'valid' if valid else 'invalid'}",
            )
        ax.plot(
            plot.boundary[:, 0],
            plot.boundary[:, 1],
            color="tab:blue",
            lw=1.8,
            zorder=2,
            label="learned boundary",
        )
        errors = int(np.sum(plot.valid != plot.predicted))
        ax.set_title(f"{plot.task}: {errors} of {len(plot.valid)} mispredicted", fontsize=10)
        ax.set_xlabel(f"total {plot.x_name}")
        ax.set_ylabel(plot.y_name if plot.y_name == TEAM_SIZE_AXIS else f"total {plot.y_name}")
        ax.grid(alpha=0.3)
    for ax in axes[len(plots) :]:
        ax.set_visible(False)
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle("Teams per task against the learned boundary (fill: label, ring: prediction)", fontsize=10)
    return _save(fig, path)


def plan_map(scene: Any, path: str | Path, execution: pd.DataFrame | None = None) -> Path:
    """The case-study map (the paper's Fig. 6): depot, task regions with their teams, every route."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Rectangle

    palette = type_colors(scene.agent_types)
    n_tasks = len(scene.tasks)
    fig = _figure(7.5, 6.5)
    ax = fig.add_subplot()
    half = scene.region_m / 2
    met = _met_by_task(execution, scene.tasks)
    for i, (x, y) in enumerate(scene.node_xy[:n_tasks]):
        held = met.get(scene.tasks[i])
        edge = "0.35" if held is None else ("tab:green" if held else "tab:red")
        ax.add_patch(
            Rectangle(
                (x - half, y - half),
                2 * half,
                2 * half,
                facecolor="0.93",
                edgecolor=edge,
                linewidth=1.5,
                zorder=1,
            )
        )
        ax.annotate(
            team_labels(scene)[i].replace(": ", ":\n"),
            (x, y + half),
            ha="center",
            va="bottom",
            fontsize=8,
            zorder=5,
        )
    depot = scene.node_xy[n_tasks]
    ax.plot(*depot, marker="s", markersize=11, color="black", zorder=6)
    ax.annotate("depot", depot, xytext=(0, -14), textcoords="offset points", ha="center", fontsize=8)
    lanes = lane_offsets(scene)
    for j, agent in enumerate(scene.agents):
        points = scene.node_xy[agent.nodes] + lanes[j]
        color = mpl_color(palette[agent.agent_type])
        ax.plot(points[:, 0], points[:, 1], color=color, linewidth=1.6, alpha=0.9, zorder=3)
        for a, b in itertools.pairwise(points):
            ax.annotate(
                "",
                xy=a + 0.55 * (b - a),
                xytext=a + 0.45 * (b - a),
                zorder=4,
                arrowprops={"arrowstyle": "-|>", "color": color, "lw": 1.4},
            )
    used = list(dict.fromkeys(a.agent_type for a in scene.agents))
    handles = [
        Line2D(
            [],
            [],
            color=mpl_color(palette[t]),
            lw=2,
            label=f"{t} ({sum(a.agent_type == t for a in scene.agents)})",
        )
        for t in used
    ]
    ax.legend(handles=handles, title="routes (agents)", fontsize=8, loc="best")
    ax.set_aspect("equal")
    if scene.area_m:
        ax.add_patch(
            Rectangle(
                (0, 0),
                scene.area_m,
                scene.area_m,
                fill=False,
                edgecolor="0.6",
                linestyle="--",
                linewidth=1.0,
                zorder=0,
            )
        )
    lo, hi = map_extent(scene)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    title = f"Plan{': ' + scene.title if scene.title else ''} — makespan {scene.makespan:.0f} s"
    if met:
        title += f", {sum(met.values())}/{len(met)} thresholds met"
    ax.set_title(title)
    ax.grid(alpha=0.2)
    return _save(fig, path)


def _met_by_task(execution: pd.DataFrame | None, tasks: Sequence[str]) -> dict[str, bool]:
    """task -> threshold met, from an execution table (empty without one)."""
    if execution is None or not len(execution) or "met" not in execution.columns:
        return {}
    return {str(t): bool(m) for t, m in zip(execution["task"], execution["met"], strict=True) if t in tasks}


def write_figures(
    exp_dir: str | Path, config: Any | None = None, evaluation: str | Path | None = None
) -> dict[str, Path]:
    """Every figure the artifacts of an experiment folder allow, into <exp_dir>/report/.

    - evaluation_errors.png: the error figure of evaluation.parquet (or `evaluation`), named apart
      from the error_distribution.png an evaluation writes beside its own table;
    - model_heatmaps.png: learned A and b (the paper's Tables IV-V) from model.json or the
      capability/requirement tables, the config's sparsity prior greying the fixed entries;
    - model_boundaries.png: also needs labels.parquet;
    - level_curves.png: a level model's per-type curves (``learning.features: levels``);
    - pattern.png: the given sparsity pattern beside the inferred one (``learning.infer_pattern``,
      from learn_report.json);
    - plan_map.png (the paper's Fig. 6): also needs `config` and allocation_report.json (and uses
      execution.parquet when present).

    Parameters
    ----------
    exp_dir : str or Path
        An experiment folder (``config.experiment_dir()``).
    config : ExperimentConfig, optional
        Its config, for the sparsity prior and the plan map.
    evaluation : str or Path, optional
        An evaluation.parquet, or a folder holding one (default: the experiment folder's).

    Returns
    -------
    dict of str to Path
        The figures written, by name ("model_heatmaps", ...).

    Raises
    ------
    DataError
        When the folder does not exist or holds nothing to draw.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from capreq.model import CapabilityModel
    >>> model = CapabilityModel(("scout",), ("P",), ("look",), [[1.0]], [[2.0]])
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     _ = artifact_path(tmp, "model").write_text(model.to_json())
    ...     written = write_figures(tmp)
    ...     names = {name: path.relative_to(tmp).as_posix() for name, path in written.items()}
    >>> names
    {'model_heatmaps': 'report/model_heatmaps.png'}
    """
    exp_dir = Path(exp_dir)
    if not exp_dir.is_dir():
        raise DataError(f"{exp_dir}: experiment folder not found")
    report = artifact_path(exp_dir, "report")
    written: dict[str, Path] = {}
    table = Path(evaluation) if evaluation else exp_dir / EVALUATION_FILES["table"]
    if table.is_dir():
        table = table / EVALUATION_FILES["table"]
    if table.exists():
        written["evaluation_errors"] = error_distribution(
            pd.read_parquet(table), report / "evaluation_errors.png"
        )
    model = None
    if has_model(exp_dir):
        model = load_model(exp_dir)
        masks = _config_masks(config)
        if masks[0] is not None and masks[0].shape[0] != len(model.capabilities):
            masks = (None, None)  # an inferred pattern with its own capabilities: grey what is zero
        written["model_heatmaps"] = model_heatmaps(model, report / "model_heatmaps.png", *masks)
        if model.levels is not None:
            written["level_curves"] = level_curves(model, report / "level_curves.png")
        learn_report = artifact_path(exp_dir, "learn_report")
        if model.meta.get("infer_pattern") and learn_report.exists():
            pattern = read_json(learn_report).get("pattern")
            if pattern:
                written["pattern"] = pattern_figure_given_learned(pattern, report / "pattern.png")
        if (labels := artifact_path(exp_dir, "labels")).exists():
            written["model_boundaries"] = model_boundaries(
                model, pd.read_parquet(labels), report / "model_boundaries.png"
            )
    boot = artifact_path(exp_dir, "bootstrap")  # drawn when the learn stage ran learning.bootstrap refits
    if boot.exists() and (boot_report := read_json(boot)).get("n_boot"):
        written["bootstrap"] = bootstrap_figure(boot_report, report / "bootstrap.png")
    if config is not None and model is not None and artifact_path(exp_dir, "allocation_report").exists():
        scenario, problem, result, execution = plan_inputs(config, exp_dir)
        scene = plan_scene(
            scenario,
            problem,
            result,
            title=config.experiment,
            region_m=config.sim.region_m,
            execution=execution,
        )
        written["plan_map"] = plan_map(scene, report / "plan_map.png", execution)
    if not written:
        raise DataError(f"{exp_dir}: nothing to draw (no evaluation.parquet, model or allocation report)")
    return written


def _config_masks(config: Any | None) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The sparsity prior of a config (None, None without one)."""
    if config is None:
        return None, None

    return masks_from_config(config)
