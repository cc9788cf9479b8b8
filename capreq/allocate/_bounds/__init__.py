"""Bounds: the horizon and time windows, and the lower bounds on a plan's makespan and energy.

One module per bound: the chain floor (tasks that must share agents run in sequence), the makespan
floor (earliest start plus tail, and the chain floor), the single-task energy floor, and the visit
floor (visit-by-visit energy and work, always finite), and the team-assignment bound (team choices
under per-type energy and work budgets, which also proves that no plan exists), and the type-flow
LP (each type's visits as an arc flow from s to u, every leg charged, cut by exact minimum cuts,
with the configurations of teams that can work at one moment priced in). The energy bound
proved by an energy-only solve of the arc model is an exact model's result and lives with them
(capreq.allocate._exact).
"""

from __future__ import annotations

from capreq.allocate._bounds._assignment import AssignmentBound, assignment_bound
from capreq.allocate._bounds._chain import chain_floor, conflicts
from capreq.allocate._bounds._energy_floor import energy_floor
from capreq.allocate._bounds._flow import FlowBound, FlowParts, flow_bound
from capreq.allocate._bounds._horizon import EPS_S, Bounds, make_bounds, serial_horizon
from capreq.allocate._bounds._makespan import makespan_floor
from capreq.allocate._bounds._visit_floor import floor_parts

__all__ = [
    "EPS_S",
    "AssignmentBound",
    "Bounds",
    "FlowBound",
    "FlowParts",
    "assignment_bound",
    "chain_floor",
    "conflicts",
    "energy_floor",
    "floor_parts",
    "flow_bound",
    "make_bounds",
    "makespan_floor",
    "serial_horizon",
]
