"""Shared look of every recording and figure: colours per agent type, label colours, the y-up map."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np

RGB = tuple[int, int, int]

# Tableau-10: distinguishable, colour-blind-friendlier than the rainbow, and the same in matplotlib.
PALETTE: tuple[RGB, ...] = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
)
VALID_RGB: RGB = (46, 160, 67)  # a valid / accepted team
INVALID_RGB: RGB = (207, 34, 46)  # an invalid / rejected team
BOUNDARY_RGB: RGB = (40, 90, 230)
REGION_RGB: RGB = (150, 150, 150)
DEPOT_RGB: RGB = (70, 70, 70)
BLOCK_RGB: dict[str, RGB] = {"light": (240, 200, 40), "heavy": (150, 75, 20)}
HIDDEN_BLOCK_RGB: RGB = (110, 110, 150)
THRESHOLD_RGB: RGB = (90, 90, 90)
LATE_RGB: RGB = INVALID_RGB
ON_TIME_RGB: RGB = VALID_RGB


# Series of the evaluation (training mode x method): one colour each, the same in every figure and
# recording whichever other series a table holds (paper entire blue, paper random orange, ...).
SERIES_MODES = ("entire", "random")
SERIES_METHODS = ("paper", "negatives", "naive")


def series_color(mode: str, method: str = "paper", pattern_error: float = 0.0) -> RGB:
    """The fixed colour of an evaluation series; a flipped-pattern series is a lighter shade of it."""
    m = SERIES_MODES.index(mode) if mode in SERIES_MODES else 0
    k = SERIES_METHODS.index(method) if method in SERIES_METHODS else len(SERIES_METHODS)
    base = PALETTE[(2 * k + m) % len(PALETTE)]
    return lighter(base, min(0.6, 2.0 * float(pattern_error))) if pattern_error else base


def type_colors(agent_types: Iterable[str]) -> dict[str, RGB]:
    """A stable colour per agent type, assigned in the given (config) order."""
    return {name: PALETTE[i % len(PALETTE)] for i, name in enumerate(dict.fromkeys(agent_types))}


def colors_for(names: Sequence[str], palette: Mapping[str, RGB]) -> np.ndarray:
    """(n, 3) uint8 colours of `names` under `palette`; an unknown name gets the neutral grey."""
    return np.array([palette.get(name, PALETTE[7]) for name in names], dtype=np.uint8).reshape(-1, 3)


def label_colors(flags: Sequence[bool] | np.ndarray) -> np.ndarray:
    """(n, 3) uint8: green where the flag is set (valid/accepted), red elsewhere."""
    flags = np.asarray(flags, dtype=bool)
    return np.where(flags[:, None], np.array(VALID_RGB), np.array(INVALID_RGB)).astype(np.uint8)


def lighter(rgb: RGB, share: float = 0.45) -> RGB:
    """`rgb` blended towards white by `share` (for a halo behind a point)."""
    return tuple(round(c + (255 - c) * share) for c in rgb)  # type: ignore[return-value]


def mpl_color(rgb: RGB) -> tuple[float, float, float]:
    """The same colour for matplotlib (0-1 floats)."""
    return (rgb[0] / 255.0, rgb[1] / 255.0, rgb[2] / 255.0)


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[object]], digits: int = 3) -> str:
    """A GitHub-markdown table; floats rounded to `digits` significant places."""

    def cell(value: object) -> str:
        if isinstance(value, (float, np.floating)):
            return "nan" if np.isnan(value) else f"{float(value):.{digits}g}"
        return str(value).replace("|", "\\|")

    lines = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)
