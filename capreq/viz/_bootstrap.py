"""The bootstrap's summaries drawn: pi(y) of every labelled team, and b_ci / a_ck with intervals.

`bootstrap_figure` writes report/bootstrap.png; `log_bootstrap` adds the same to the rerun model
view (under model/bootstrap/). Both read bootstrap.json's contents (`capreq.learn.bootstrap_from_labels`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from capreq.errors import DataError
from capreq.io import write_with

DPI = 130


def _tables(report: dict[str, Any]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The acceptance and agents-alone tables of a bootstrap report (DataError without refits)."""
    if not report.get("n_boot"):
        raise DataError("bootstrap.json holds no refits: set learning.bootstrap and rerun the learn stage")
    accept = pd.DataFrame(report["acceptance"])
    agents = pd.DataFrame(report["agents_alone"]).astype({"median": float, "low": float, "high": float})
    return accept, agents


def bootstrap_figure(report: dict[str, Any], path: str | Path) -> Path:
    """Two panels: pi(y) per labelled team by task (coloured by label), b_ci / a_ck with intervals.

    Parameters
    ----------
    report : dict
        bootstrap.json's contents.
    path : str or Path
        Where the PNG goes.

    Returns
    -------
    Path
        The written figure.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> report = {"n_boot": 10, "level": 0.9, "acceptance": [
    ...     {"task": "look", "team_id": "1-0", "pi": 0.4, "valid": False},
    ...     {"task": "look", "team_id": "2-0", "pi": 1.0, "valid": True}],
    ...     "agents_alone": [{"capability": "P", "task": "look", "agent_type": "scout",
    ...                       "median": 2.0, "low": 2.0, "high": 3.0}]}
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     bootstrap_figure(report, Path(tmp) / "bootstrap.png").name
    'bootstrap.png'
    """
    from matplotlib.figure import Figure

    accept, agents = _tables(report)
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    left, right = fig.subplots(1, 2, width_ratios=[1, 1.4])
    tasks = list(dict.fromkeys(accept["task"]))
    rng = np.random.default_rng(0)  # horizontal jitter only, so the figure is the same every run
    for x, task in enumerate(tasks):
        rows = accept[accept["task"] == task]
        jitter = x + rng.uniform(-0.25, 0.25, len(rows))
        valid = rows["valid"].to_numpy(bool) if "valid" in rows else np.zeros(len(rows), bool)
        left.scatter(
            jitter[valid],
            rows["pi"][valid],
            s=18,
            color="tab:green",
            label="labelled valid" if x == 0 else None,
        )
        left.scatter(
            jitter[~valid],
            rows["pi"][~valid],
            s=18,
            color="tab:red",
            marker="x",
            label="labelled invalid" if x == 0 else None,
        )
    left.axhline(0.95, color="grey", lw=0.8, ls="--")
    left.set_xticks(range(len(tasks)), tasks, rotation=30, ha="right")
    left.set_ylabel("pi(y): share of refits accepting the team")
    left.set_ylim(-0.03, 1.03)
    left.set_title(f"acceptance of the labelled teams ({report['n_boot']} refits)")
    left.legend(loc="lower right", fontsize=8)
    _agents_panel(right, agents, float(report.get("level", 0.9)))
    return write_with(path, lambda handle: fig.savefig(handle, format="png", dpi=DPI))


def _agents_panel(ax: Any, agents: pd.DataFrame, level: float) -> None:
    """b_ci / a_ck: median and interval per (capability, task, type); an open end is drawn as an arrow."""
    finite = agents[np.isfinite(agents["median"])].reset_index(drop=True)
    ends = finite[["low", "median", "high"]].to_numpy(float).ravel()
    ends = ends[np.isfinite(ends)]
    top = float(ends.max()) if len(ends) and ends.max() > 0 else 1.0
    for y, row in finite.iterrows():
        high = row["high"] if math.isfinite(row["high"]) else top * 1.15
        ax.plot([row["low"], high], [y, y], color="tab:blue", lw=2)
        ax.plot(row["median"], y, "o", color="black", ms=4)
        if not math.isfinite(row["high"]):
            ax.annotate(
                "", (high, y), (high - 0.05 * top, y), arrowprops={"arrowstyle": "->", "color": "tab:blue"}
            )
    labels = [f"{r.capability}/{r.task}/{r.agent_type}" for r in finite.itertuples()]
    ax.set_yticks(range(len(finite)), labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel(f"b_ci / a_ck: type-k agents alone meeting it (median, {level:.0%} interval)")
    ax.set_title("how many agents of one type a requirement takes")


def bootstrap_markdown(report: dict[str, Any]) -> str:
    """The two tables as markdown, for the rerun model view."""
    accept, agents = _tables(report)
    lines = [f"# Bootstrap: {report['n_boot']} refits", "", "| task | team | pi |", "|---|---|---|"]
    lines += [f"| {r.task} | {r.team_id} | {r.pi:.2f} |" for r in accept.itertuples()]
    lines += ["", "| capability | task | agent type | median b/a | low | high |", "|---|---|---|---|---|---|"]
    lines += [
        f"| {r.capability} | {r.task} | {r.agent_type} | {r.median:.2f} | {r.low:.2f} | {r.high:.2f} |"
        for r in agents.itertuples()
    ]
    return "\n".join(lines)


def log_bootstrap(rec: Any, report: dict[str, Any], *, entity_prefix: str = "model") -> None:
    """Log pi(y) per task as a bar chart (teams in table order) and the tables as a document.

    Parameters
    ----------
    rec : rerun.RecordingStream
        The model recording's stream.
    report : dict
        bootstrap.json's contents (with refits).
    entity_prefix : str, default "model"
        The model view's prefix; the bootstrap goes under ``<prefix>/bootstrap/``.
    """
    import rerun as rr

    accept, _ = _tables(report)
    prefix = f"{entity_prefix.strip('/')}/bootstrap"
    for task, rows in accept.groupby("task", sort=False):
        rec.log(f"{prefix}/acceptance/{task}", rr.BarChart(rows["pi"].to_numpy(float)), static=True)
    rec.log(
        f"{prefix}/tables",
        rr.TextDocument(bootstrap_markdown(report), media_type="text/markdown"),
        static=True,
    )


def bootstrap_tab(report: dict[str, Any], entity_prefix: str = "model") -> Any:
    """The model view's bootstrap tab: pi per task as bars beside the tables."""
    import rerun.blueprint as rrb

    accept, _ = _tables(report)
    prefix = f"{entity_prefix.strip('/')}/bootstrap"
    bars = [
        rrb.BarChartView(origin=f"{prefix}/acceptance/{task}", name=f"pi(y) of {task}'s labelled teams")
        for task in dict.fromkeys(accept["task"])
    ]
    tables = rrb.TextDocumentView(origin=f"{prefix}/tables", name="pi(y) and b/a intervals")
    return rrb.Horizontal(rrb.Grid(*bars), tables, column_shares=[3, 2], name="bootstrap")
