"""Exact windows: without listable routes a window is the arc model alone, decoded from its flow."""

from __future__ import annotations

import pytest

from capreq.allocate import check_plan, solve_allocation
from capreq.allocate._decompose import _windows as windows
from capreq.bench.allocate import random_instance


def test_arc_only_window_decodes_its_flow(monkeypatch: pytest.MonkeyPatch) -> None:
    """With no listable routes a window is the arc model alone; its plan comes from the arc flow."""
    monkeypatch.setattr(windows, "add_route_columns", lambda *args, **kwargs: False)
    problem = random_instance(7, 1)  # the plan search alone does not reach this one's optimum
    result = solve_allocation(problem, time_limit_s=60)
    assert result.source == "milp" and result.routes
    monkeypatch.undo()
    other = solve_allocation(problem, time_limit_s=60)  # the same sweep, route columns listed
    # Each plan is no better than the other's proved bound (equal optima once both are proved).
    assert result.objective >= other.bound - 1e-2 and other.objective >= result.bound - 1e-2
    assert check_plan(problem, result) == []
