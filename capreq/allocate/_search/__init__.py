"""Plan search without a solver: greedy insertion, annealing on the task order, and plan-level LNS.

The greedy serves tasks in a given order with the cheapest minimal valid team; the annealing searches
over that order; the large-neighbourhood search ruins and recreates whole plans, keeping teams in
sync. Every step count is fixed by the instance and the seed, so a seed gives one plan.
"""

from __future__ import annotations

from capreq.allocate._search._annealing import HeuristicPlan, heuristic_plan, neighbour_order
from capreq.allocate._search._greedy import Greedy
from capreq.allocate._search._lns import improve, solo_types

__all__ = ["Greedy", "HeuristicPlan", "heuristic_plan", "improve", "neighbour_order", "solo_types"]
