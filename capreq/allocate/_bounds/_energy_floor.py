"""The single-task energy floor: no plan spends less than the cheapest valid team of its costliest task."""

from __future__ import annotations

import numpy as np

from capreq.allocate._problem import AllocationProblem
from capreq.allocate._teams import Preprocessed


def energy_floor(problem: AllocationProblem, pre: Preprocessed) -> float:
    """Least energy any plan spends: the cheapest valid team of the costliest task, each s -> i -> u."""
    s, u = problem.start, problem.terminal
    floor = 0.0
    for i in np.flatnonzero(problem.needs_team()):
        per_agent = pre.energy_sp[:, s, i] + pre.energy_sp[:, i, u]
        floor = max(floor, float((pre.teams[i] @ per_agent).min()))
    return floor
