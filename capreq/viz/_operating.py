"""The operating characteristic of sequential labelling rules as a figure (numbers: capreq.trials)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import pandas as pd

from capreq.viz._figures import _figure, _save


def plot_operating_characteristic(
    tables: Mapping[str, pd.DataFrame], path: str | Path, min_probability: float | None = None
) -> Path:
    """Acceptance probability and expected trials against P(success), one line per rule.

    Parameters
    ----------
    tables : mapping of str to DataFrame
        Rule name -> `capreq.trials.operating_characteristic` table (p, accept, expected_trials).
    path : str or Path
        The PNG to write (atomically).
    min_probability : float, optional
        Drawn as a vertical line: the success rate a valid team must reach.

    Returns
    -------
    Path
    """
    fig = _figure(8.0, 3.2)
    accept_ax, trials_ax = fig.subplots(1, 2)
    for name, table in tables.items():
        accept_ax.plot(table["p"], table["accept"], marker="o", markersize=3, label=name)
        trials_ax.plot(table["p"], table["expected_trials"], marker="o", markersize=3, label=name)
    for ax, label in ((accept_ax, "P(labelled valid)"), (trials_ax, "expected trials per team")):
        ax.set_xlabel("true P(success)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if min_probability is not None:
            ax.axvline(min_probability, color="grey", linestyle="--", linewidth=1)
    accept_ax.legend(loc="upper left")
    return _save(fig, path)
