"""The strong formulation's decomposition: a makespan sweep over a route relaxation, then exact windows.

The route relaxation drops synchronisation: one valid team per task, its agents covered by
single-agent routes (the columns, listed by labelling). Swept over deadlines it bounds every
makespan interval from below; relaxed route sets are repaired into plans; the open intervals are
solved exactly as windows of the arc model.
"""

from __future__ import annotations

from capreq.allocate._decompose._columns import (
    RouteColumn,
    add_route_columns,
    dominant_orders,
    enumerate_routes,
    route_arcs,
)
from capreq.allocate._decompose._makespan_sweep import Interval, RouteRelaxation, Sweep, refine, sweep
from capreq.allocate._decompose._repair import repair
from capreq.allocate._decompose._route_labelling import dominant_routes, dominant_routes_within
from capreq.allocate._decompose._strong import applicable, solve_strong
from capreq.allocate._decompose._windows import Plan, solve_windows

__all__ = [
    "Interval",
    "Plan",
    "RouteColumn",
    "RouteRelaxation",
    "Sweep",
    "add_route_columns",
    "applicable",
    "dominant_orders",
    "dominant_routes",
    "dominant_routes_within",
    "enumerate_routes",
    "refine",
    "repair",
    "route_arcs",
    "solve_strong",
    "solve_windows",
    "sweep",
]
