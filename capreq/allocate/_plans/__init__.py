"""Plans: a solved model's flow as routes, the earliest schedule of routes, and the plan checker.

The checker reads only the problem and the result, never a model, so it also judges plans made
elsewhere.
"""

from __future__ import annotations

from capreq.allocate._plans._check import REL, check_plan
from capreq.allocate._plans._decode import decompose_flow
from capreq.allocate._plans._schedule import (
    Route,
    Schedule,
    next_legs,
    over_energy,
    precedence_order,
    route_energy,
    route_finish,
    schedule,
)

__all__ = [
    "REL",
    "Route",
    "Schedule",
    "check_plan",
    "decompose_flow",
    "next_legs",
    "over_energy",
    "precedence_order",
    "route_energy",
    "route_finish",
    "schedule",
]
