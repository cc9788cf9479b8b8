"""What a learned model's shape and pattern look like: level curves per type, given vs inferred pattern."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from capreq.errors import DataError
from capreq.model import CapabilityModel
from capreq.viz._draw import _figure, _heatmap, _save


def level_curves(model: CapabilityModel, path: str | Path) -> Path:
    """One panel per capability: what y agents of each type add (solid), and y times the first (dotted).

    Parameters
    ----------
    model : CapabilityModel
        A level model (``model.features == "levels"``).
    path : str or Path
        The PNG to write.

    Returns
    -------
    Path
        The figure written.

    Raises
    ------
    DataError
        When the model is cumulative (its curves are the straight lines of A).
    """
    if model.levels is None:
        raise DataError("level_curves needs a level model (learning.features: levels)")
    counts = np.arange(model.levels.shape[2] + 2)
    n_caps = len(model.capabilities)
    columns = min(n_caps, 4)
    rows = int(np.ceil(n_caps / columns))
    fig = _figure(3.0 * columns, 2.4 * rows + 0.4)
    axes = np.atleast_1d(fig.subplots(rows, columns, squeeze=False)).ravel()
    for c, ax in enumerate(axes):
        if c >= n_caps:
            ax.set_axis_off()
            continue
        for k, name in enumerate(model.agent_types):
            if model.A[c, k] <= model.tol:
                continue
            alone = np.zeros((len(counts), len(model.agent_types)))
            alone[:, k] = counts
            (line,) = ax.plot(
                counts, model.team_capability(alone)[:, c], marker="o", markersize=3, label=name
            )
            ax.plot(counts, counts * model.A[c, k], linestyle=":", color=line.get_color(), linewidth=1)
        ax.set(title=model.capabilities[c], xlabel="agents of the type", xticks=counts)
        ax.legend(fontsize=6)
    fig.suptitle("level model: what each type's agents add (dotted: cumulative)", fontsize=9)
    return _save(fig, path)


def pattern_figure_given_learned(pattern: Mapping[str, Any], path: str | Path) -> Path:
    """The given sparsity pattern beside the inferred one (the learn report's ``pattern``).

    Parameters
    ----------
    pattern : mapping
        ``{"given": {...}, "learned": {...}}``, each with ``capability_mask`` (capability -> agent
        types) and ``requirement_mask`` (task -> capabilities), as the learn stage writes them.
    path : str or Path
        The PNG to write.

    Returns
    -------
    Path
        The figure written: four panels, which types hold each capability and which capabilities
        each task needs, given and learned.
    """
    try:
        given, learned = pattern["given"], pattern["learned"]
    except KeyError as exc:
        raise DataError(f"pattern: missing {exc.args[0]!r} (the learn report's pattern field)") from None
    types = sorted({t for part in (given, learned) for ts in part["capability_mask"].values() for t in ts})
    tasks = list(given["requirement_mask"])
    fig = _figure(10.0, 1.5 + 0.35 * max(len(types), len(tasks), 4))
    axes = fig.subplots(1, 4)
    for j, (part, title) in enumerate(((given, "given"), (learned, "inferred"))):
        caps = list(part["capability_mask"])
        holds = np.array([[t in part["capability_mask"][c] for c in caps] for t in types], dtype=float)
        needs = np.array(
            [[c in part["requirement_mask"].get(i, []) for c in caps] for i in tasks], dtype=float
        )
        _heatmap(axes[2 * j], holds, types, caps, f"{title}: types holding", None)
        _heatmap(axes[2 * j + 1], needs, tasks, caps, f"{title}: tasks needing", None)
    return _save(fig, path)
