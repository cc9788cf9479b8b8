"""How long building an exact model takes here: a prior per arc, corrected by each build measured.

PuLP builds models in Python, row by row, so on a 50-task fleet building the arc model alone can take
longer than the whole time limit. Before a build the solve compares its expected seconds with the
time left; after a build the measured rate replaces the prior for the rest of the call.
"""

from __future__ import annotations

from capreq.allocate._teams import Preprocessed

BUILD_SECONDS_PER_ARC = 2e-3  # a prior: 30 tasks and 1,000 arcs took 2-6 s on a loaded 2-core machine


def model_arcs(pre: Preprocessed) -> int:
    """Arcs of the arc model: per type, (tasks it may serve + 2 depots) squared."""
    return int((((pre.team_ub > 0).sum(axis=1) + 2) ** 2).sum())


def note_build(pre: Preprocessed, seconds: float, info: dict) -> None:
    """Remember the slowest measured build rate of this call in `info["seconds_per_arc"]`."""
    if seconds > 0:
        rate = seconds / max(1, model_arcs(pre))
        info["seconds_per_arc"] = max(rate, info.get("seconds_per_arc", 0.0))
