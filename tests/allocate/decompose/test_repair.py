"""Plans from relaxed route sets: one global task order untangles crossing routes."""

from __future__ import annotations

import numpy as np
import pytest

from capreq.allocate import AllocationProblem
from capreq.allocate._decompose import repair
from capreq.allocate._plans import schedule


def _two_type_problem():
    """Two tasks 10 m either side of the depot; each needs one agent of each of two types."""
    nodes = np.array([[10.0, 0.0], [-10.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    dist = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)

    return AllocationProblem(
        np.eye(2),
        np.ones((2, 2)),
        np.array([1, 1]),
        np.stack([dist, dist]),
        np.full((2, 2), 5.0),
        np.stack([dist, dist]),
        np.full(2, 100.0),
    )


def test_repair_untangles_crossing_routes() -> None:
    """Agents visiting the two shared tasks in opposite orders deadlock; the repair orders both alike."""
    problem = _two_type_problem()
    crossing = [(0, [2, 0, 1, 3]), (1, [2, 1, 0, 3])]
    with pytest.raises(ValueError):
        schedule(problem, crossing)
    fixed = repair(problem, crossing, np.random.default_rng(0))
    assert fixed is not None
    routes, plan = fixed
    assert routes[0][1] == routes[1][1]  # one global order
    assert plan.makespan == pytest.approx(10 + 5 + 20 + 5 + 10)
    assert plan.energy == pytest.approx(80.0)
