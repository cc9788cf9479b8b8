"""Allocation: the teaming, routing and scheduling MILP with learned constraints, and checked plans."""

from __future__ import annotations

from capreq.allocate.check import check_plan
from capreq.allocate.problem import AllocationProblem, AllocationResult
from capreq.allocate.solve import DEFAULT_FORMULATION, FORMULATIONS, solve_allocation
from capreq.allocate.solvers import available_solvers

__all__ = [
    "DEFAULT_FORMULATION",
    "FORMULATIONS",
    "AllocationProblem",
    "AllocationResult",
    "available_solvers",
    "check_plan",
    "solve_allocation",
]
