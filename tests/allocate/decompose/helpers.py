"""What the decomposition tests share: a problem's preprocessing, bounds and allowed edges."""

from __future__ import annotations

import numpy as np

from capreq.allocate import AllocationProblem
from capreq.allocate._bounds import Bounds, make_bounds
from capreq.allocate._exact import edges
from capreq.allocate._search import heuristic_plan
from capreq.allocate._teams import Preprocessed, preprocess


def greedy_setup(
    problem: AllocationProblem,
) -> tuple[Preprocessed, Bounds, list[set[tuple[int, int]]], float]:
    """Preprocessing, bounds from the greedy plan, and the allowed edges per type."""
    pre = preprocess(problem)
    start = heuristic_plan(problem, pre, rng=np.random.default_rng(0))
    assert start is not None
    bounds = make_bounds(problem, pre, start.plan.objective)
    allowed = [set(edges(problem, pre, bounds, k)) for k in range(problem.n_types)]
    return pre, bounds, allowed, start.plan.objective
