"""Small matplotlib helpers every figure module shares: a headless figure, atomic PNG, a heatmap."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from capreq.io import write_with

DPI = 130
ZERO_GREY = (0.65, 0.65, 0.65)  # the paper greys out the entries the sparsity prior fixes at zero


def _figure(width: float, height: float) -> Any:
    """A matplotlib Figure not tied to any GUI backend (safe in threads and headless)."""
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")


def _save(fig: Any, path: str | Path) -> Path:
    """Write a figure as PNG atomically."""
    return write_with(path, lambda handle: fig.savefig(handle, format="png", dpi=DPI))


def _heatmap(
    ax: Any, values: np.ndarray, rows: Sequence[str], cols: Sequence[str], title: str, mask: np.ndarray | None
) -> Any:
    """One annotated heatmap; entries outside the mask (fixed at zero) drawn grey as in the paper."""
    from matplotlib import colormaps

    free = np.ones_like(values, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    shown = np.ma.masked_where(~free, values)
    cmap = colormaps["viridis"].with_extremes(bad=ZERO_GREY)
    image = ax.imshow(shown, cmap=cmap, vmin=0.0, vmax=max(float(values.max()), 1e-9), aspect="auto")
    ax.set_xticks(range(len(cols)), cols, rotation=30, ha="right")
    ax.set_yticks(range(len(rows)), rows)
    ax.set_title(title)
    top = float(values.max()) or 1.0
    for i in range(values.shape[0]):
        for j in range(values.shape[1]):
            ink = "white" if free[i, j] and values[i, j] < 0.6 * top else "black"
            ax.text(j, i, f"{values[i, j]:.2g}", ha="center", va="center", fontsize=9, color=ink)
    return image
