"""The figure of learned sparsity patterns: prediction error and pattern F1 per case and pattern mode."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from capreq.errors import DataError
from capreq.viz._figures import _figure, _save

KINDS = {
    "given": "true pattern given",
    "unknown": "pattern unknown (learned)",
    "flipped": "pattern flipped, repaired",
}
COLORS = {"given": "C0", "unknown": "C1", "flipped": "C2"}


def pattern_figure(evaluation: pd.DataFrame, path: str | Path) -> Path:
    """Bars per case: mean prediction error (%) and mean pattern F1 for each pattern mode.

    Parameters
    ----------
    evaluation : DataFrame
        `capreq.experiment.evaluate` output with a ``pattern`` column (given, unknown, flipped).
    path : str or Path
        The PNG to write.

    Returns
    -------
    Path
        The figure written.

    Raises
    ------
    DataError
        When the table has no ``pattern`` column.
    """
    if "pattern" not in evaluation.columns:
        raise DataError("evaluation table: no 'pattern' column (run evaluate with patterns=...)")
    cases = sorted(int(c) for c in evaluation["case"].unique())
    kinds = [k for k in KINDS if (evaluation["pattern"] == k).any()]
    fig = _figure(9.0, 3.4)
    err_ax, f1_ax = fig.subplots(1, 2)
    width = 0.8 / max(len(kinds), 1)
    x = np.arange(len(cases))
    for j, kind in enumerate(kinds):
        sel = evaluation[evaluation["pattern"] == kind].groupby("case")
        error = sel["error"].mean().reindex(cases) * 100
        err_ax.bar(x + j * width, error.to_numpy(), width, label=KINDS[kind], color=COLORS[kind])
        if kind != "given":
            f1 = sel["pattern_f1"].mean().reindex(cases)
            projected = sel["projected_f1"].mean().reindex(cases)
            f1_ax.bar(x + j * width, f1.to_numpy(), width, label=KINDS[kind], color=COLORS[kind])
            f1_ax.scatter(x + j * width, projected.to_numpy(), marker="_", s=200, color="black", zorder=3)
    err_ax.axhline(1.0, color="grey", linestyle=":", linewidth=1)
    err_ax.set(
        xticks=x + width * (len(kinds) - 1) / 2, xticklabels=cases, xlabel="case", ylabel="mean error %"
    )
    err_ax.set_title("prediction error (dotted: 1 %)", fontsize=9)
    err_ax.legend(fontsize=7)
    f1_ax.axhline(0.9, color="grey", linestyle=":", linewidth=1)
    f1_ax.set(xticks=x + width * (len(kinds) - 1) / 2, xticklabels=cases, xlabel="case", ylim=(0, 1.05))
    f1_ax.set_title("pattern F1 after matching rows (ticks: on each task's own types)", fontsize=9)
    f1_ax.legend(fontsize=7, loc="lower left")
    return _save(fig, path)
