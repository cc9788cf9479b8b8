"""The energy-only solve of the arc model: a proved lower bound on every plan's energy."""

from __future__ import annotations

from capreq.allocate import solve_allocation
from capreq.allocate._bounds import energy_floor
from capreq.allocate._exact import energy_lower_bound
from capreq.allocate._solve_info import SolveInfo
from capreq.allocate._teams import preprocess
from capreq.bench.allocate import random_instance


def test_energy_bound_lies_between_the_single_task_floor_and_the_optimal_plan() -> None:
    """The energy-only solve bounds every plan's energy from below, and beats the one-task floor."""
    problem = random_instance(4, 0)
    pre = preprocess(problem)
    info = SolveInfo()
    bound = energy_lower_bound(problem, pre, "highs", 2, 20.0, info)
    best = solve_allocation(problem, time_limit_s=30)
    assert best.status == "optimal"
    assert energy_floor(problem, pre) < bound <= best.energy + 1e-6
    assert info.energy_lower_bound == bound
