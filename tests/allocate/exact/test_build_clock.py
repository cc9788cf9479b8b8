"""A model build stops between its parts once its deadline has passed, and the solve goes on without it."""

from __future__ import annotations

import time

import pytest

from capreq.allocate import check_plan, solve_allocation
from capreq.allocate._bounds import make_bounds
from capreq.allocate._exact import BuildTimeout, build_arc, energy_lower_bound
from capreq.allocate._solve_info import SolveInfo
from capreq.allocate._teams import preprocess
from capreq.bench.allocate import random_instance


def test_a_build_past_its_deadline_stops() -> None:
    problem = random_instance(6, 0)
    pre = preprocess(problem)
    bounds = make_bounds(problem, pre, None)
    with pytest.raises(BuildTimeout):
        build_arc(problem, pre, bounds, False, time.perf_counter() - 1.0)
    assert build_arc(problem, pre, bounds, False).lp.numConstraints() > 0  # no deadline: the whole model


def test_the_energy_bound_says_when_its_build_ran_out() -> None:
    """A build that outlasts half of its time leaves no bound, a reason and a slower rate behind."""
    problem = random_instance(6, 0)
    pre = preprocess(problem)
    info = SolveInfo(seconds_per_arc=1e-9)  # the estimate says the build fits
    assert energy_lower_bound(problem, pre, "highs", 1, 1e-6, info) is None
    assert info.energy_bound is not None and info.energy_bound.startswith("stopped")
    assert info.seconds_per_arc is not None and info.seconds_per_arc > 1e-9
    result = solve_allocation(problem, time_limit_s=10)
    assert check_plan(problem, result) == []
