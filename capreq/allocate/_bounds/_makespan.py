"""The makespan floor: the least t_u of any plan within a horizon's time windows.

Every task that needs a team starts no earlier than its earliest start and then needs at least its
tail to reach u; tasks that must share agents run one after another (the chain floor).
"""

from __future__ import annotations

from capreq.allocate._bounds._horizon import Bounds
from capreq.allocate._problem import AllocationProblem


def makespan_floor(problem: AllocationProblem, bounds: Bounds) -> float:
    """A lower bound on any plan's makespan: each task's earliest start plus tail, and the chain floor."""
    needs = problem.needs_team()
    served = bounds.earliest[needs] + bounds.tail[needs]
    return max(float(served.max()) if served.size else 0.0, bounds.chain_floor)
