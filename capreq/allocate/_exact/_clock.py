"""How long building an exact model takes here: a prior per arc, corrected by each build measured.

PuLP builds models in Python, row by row, so on a 50-task fleet building the arc model alone can take
longer than the whole time limit. Before a build the solve compares its expected seconds with the
time left; a probe at the start of the call measures the machine's current speed, and after a
build the measured rate replaces the estimate when it is slower. A build also stops between its
parts once its deadline has passed (`BuildTimeout`), so a machine that slows down during the build
costs at most one part's time.
"""

from __future__ import annotations

import time

from capreq.allocate._pulp import import_pulp
from capreq.allocate._solve_info import SolveInfo
from capreq.allocate._teams import Preprocessed

BUILD_SECONDS_PER_ARC = 2e-3  # a prior: 30 tasks and 1,000 arcs took 2-6 s on a loaded 2-core machine
PROBE_SHARE = 0.1  # seconds per arc of a build / seconds of the calibration probe
MIN_SECONDS_PER_ARC = 3e-4  # no faster than this, whatever the probe says


class BuildTimeout(Exception):
    """A model build passed its deadline between two of its parts; the caller goes on without it."""


def on_time(deadline: float) -> None:
    """Raise BuildTimeout once `deadline` (a `time.perf_counter()` value) has passed."""
    if time.perf_counter() > deadline:
        raise BuildTimeout


def model_arcs(pre: Preprocessed) -> int:
    """Arcs of the arc model: per type, (tasks it may serve + 2 depots) squared."""
    return int((((pre.team_ub > 0).sum(axis=1) + 2) ** 2).sum())


def build_estimate(pre: Preprocessed, info: SolveInfo) -> float:
    """Seconds building the arc model would take: the call's rate (else the prior) times its arcs."""
    rate = info.seconds_per_arc if info.seconds_per_arc is not None else BUILD_SECONDS_PER_ARC
    return rate * model_arcs(pre)


def note_build(pre: Preprocessed, seconds: float, info: SolveInfo) -> None:
    """Remember the slowest measured build rate of this call in `info.seconds_per_arc`."""
    if seconds > 0:
        rate = seconds / max(1, model_arcs(pre))
        info.seconds_per_arc = max(rate, info.seconds_per_arc or 0.0)


def calibrate(info: SolveInfo) -> None:
    """Measure this machine's current PuLP speed: 50 rows of a tiny model, scaled to a per-arc rate.

    A model build costs about a tenth of this probe per arc (measured for the arc model at 10 and
    20 tasks); on a shared machine the probe sees the load of the moment, which a fixed prior cannot.
    """
    pulp = import_pulp()
    began = time.perf_counter()
    lp = pulp.LpProblem("probe", pulp.LpMinimize)
    x = [lp.add_variable(f"x{i}", 0, 1) for i in range(25)]
    for i in range(50):
        lp += pulp.lpSum(x[(i + j) % 25] * (j + 1.0) for j in range(5)) <= 3, f"r{i}"
    probe = time.perf_counter() - began
    info.seconds_per_arc = max(PROBE_SHARE * probe, MIN_SECONDS_PER_ARC, info.seconds_per_arc or 0.0)
