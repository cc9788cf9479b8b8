"""Figures of spending fewer trials: labelling rules' operating characteristic, error vs labelled teams."""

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


def plot_sampling_curves(curves: pd.DataFrame, path: str | Path, target: float | None = 0.005) -> Path:
    """The learned model's error against labelled teams per task, one panel per case, a line per strategy.

    Parameters
    ----------
    curves : DataFrame
        Columns case, seed, strategy, per_task, error (`capreq.experiment.sampling_curves`); seeds
        are averaged.
    path : str or Path
        The PNG to write (atomically).
    target : float, optional
        Drawn as a horizontal line.

    Returns
    -------
    Path
    """
    cases = sorted(curves["case"].unique())
    columns = min(4, len(cases))
    rows = -(-len(cases) // columns)
    fig = _figure(3.0 * columns, 2.6 * rows)
    axes = fig.subplots(rows, columns, squeeze=False).ravel()
    for ax, case in zip(axes, cases, strict=False):
        mine = curves[curves["case"] == case]
        for strategy, group in mine.groupby("strategy", sort=False):
            mean = group.groupby("per_task")["error"].mean() * 100
            ax.plot(mean.index, mean.to_numpy(), marker="o", markersize=3, label=str(strategy))
        if target is not None:
            ax.axhline(target * 100, color="grey", linestyle="--", linewidth=1)
        ax.set_title(f"case {case}")
        ax.set_xlabel("labelled teams per task")
        ax.set_ylabel("error %")
        ax.set_yscale("symlog", linthresh=0.1)
        ax.grid(alpha=0.3)
    for ax in axes[len(cases) :]:
        ax.set_visible(False)
    axes[0].legend()
    return _save(fig, path)
