"""The computational evaluation in rerun: error and fit time per case, one series per training group."""

from __future__ import annotations

from typing import Any

import pandas as pd

from capreq.errors import DataError
from capreq.viz._style import markdown_table, series_color

CASE = "case"  # a sequence timeline: the plots' x axis is the case number
STATS = ("mean", "min", "max")


def evaluation_groups(df: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """(label, rows) per training group: mode / method (/ pattern error when it varies)."""
    missing = [c for c in ("case", "mode", "method", "error", "fit_s") if c not in df.columns]
    if missing:
        raise DataError(f"evaluation table: missing column(s) {missing}")
    keys = ["mode", "method"] + (
        ["pattern_error"] if "pattern_error" in df.columns and df["pattern_error"].nunique() > 1 else []
    )
    groups = []
    for values, rows in df.groupby(keys, sort=True):
        values = values if isinstance(values, tuple) else (values,)
        label = "_".join(
            str(v) if k != "pattern_error" else f"flip{float(v):.0%}".replace("%", "pct")
            for k, v in zip(keys, values, strict=True)
        )
        groups.append((label, rows))
    return groups


def case_stats(rows: pd.DataFrame, column: str) -> pd.DataFrame:
    """Per case: mean, min and max of `column` over the seeds (NaN rows, failed fits, dropped)."""
    return rows.groupby("case")[column].agg(list(STATS)).dropna(how="all").sort_index()


def log_evaluation(rec: Any, evaluation: pd.DataFrame, entity_prefix: str = "evaluation") -> list[str]:
    """Log error (%) and fit time (s) per case for every group; returns the group labels."""
    import rerun as rr

    prefix = entity_prefix.strip("/")
    labels = []
    for label, rows in evaluation_groups(evaluation):
        labels.append(label)
        first = rows.iloc[0]
        # the error figure's colour for the same series (capreq.viz._figures.error_distribution)
        color = series_color(first["mode"], first["method"], float(first.get("pattern_error", 0.0)))
        for metric, column, scale in (("error_pct", "error", 100.0), ("fit_s", "fit_s", 1.0)):
            stats = case_stats(rows, column) * scale
            entity = f"{prefix}/{metric}/{label}"
            rec.log(
                entity,
                rr.SeriesLines(
                    names=[f"{label} {s}" for s in STATS], colors=[color] * 3, widths=[2.5, 0.8, 0.8]
                ),
                static=True,
            )
            if len(stats):
                rec.send_columns(
                    entity,
                    indexes=[rr.TimeColumn(CASE, sequence=stats.index.to_numpy())],
                    columns=rr.Scalars.columns(scalars=stats[list(STATS)].to_numpy()).partition(
                        [len(STATS)] * len(stats)
                    ),
                )
    rec.log(
        f"{prefix}/table",
        rr.TextDocument(evaluation_markdown(evaluation), media_type="text/markdown"),
        static=True,
    )
    return labels


def evaluation_markdown(evaluation: pd.DataFrame) -> str:
    """Per case and group: runs, mean/max error (%), median fit time (s)."""
    rows = []
    for label, group in evaluation_groups(evaluation):
        for case, sel in group.groupby("case"):
            rows.append(
                [
                    case,
                    label,
                    len(sel),
                    100 * sel["error"].mean(),
                    100 * sel["error"].max(),
                    sel["fit_s"].median(),
                ]
            )
    rows.sort(key=lambda r: (r[0], r[1]))
    return "### Prediction error and fit time per case\n\n" + markdown_table(
        ["case", "group", "runs", "mean error %", "max error %", "median fit s"], rows
    )


def evaluation_blueprint(labels: list[str], entity_prefix: str = "evaluation") -> Any:
    """Error and fit-time plots over the case axis, and the table."""
    import rerun.blueprint as rrb

    prefix = entity_prefix.strip("/")
    plots = rrb.Vertical(
        rrb.TimeSeriesView(origin=f"{prefix}/error_pct", name="prediction error (%) per case"),
        rrb.TimeSeriesView(origin=f"{prefix}/fit_s", name="fit time (s) per case"),
    )
    layout = rrb.Horizontal(
        plots, rrb.TextDocumentView(origin=f"{prefix}/table", name="table"), column_shares=[3, 2]
    )
    return rrb.Blueprint(
        layout,
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=CASE, state="collapsed"),
    )
