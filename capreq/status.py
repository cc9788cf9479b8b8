"""One solver-status vocabulary for every LP and MILP capreq solves, whichever solver ran it.

The learner's LPs (scipy's HiGHS, highspy, cvxpy) and the allocation MILPs (PuLP with CBC or HiGHS,
highspy) all report a `SolverStatus`; its values are the words written into model.json,
learn_report.json and allocation_report.json. The `from_*` functions translate each solver's own
codes, so no other module spells a status.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Any


class SolverStatus(StrEnum):
    """How a solve ended.

    Examples
    --------
    >>> SolverStatus.from_linprog(2)
    <SolverStatus.INFEASIBLE: 'infeasible'>
    >>> SolverStatus.OPTIMAL.has_solution, SolverStatus.NO_SOLUTION.has_solution
    (True, False)
    >>> SolverStatus.FEASIBLE == "feasible"  # a str: JSON and tables hold the plain word
    True
    """

    OPTIMAL = "optimal"  # proved optimal (within the solver's gap tolerance)
    FEASIBLE = "feasible"  # a solution that a time or node limit kept from being proved optimal
    INFEASIBLE = "infeasible"  # no point satisfies the constraints
    UNBOUNDED = "unbounded"  # the objective improves without limit
    INFEASIBLE_OR_UNBOUNDED = "infeasible or unbounded"  # presolve proved one of the two
    NO_SOLUTION = "no_solution"  # a limit stopped the solve before any solution was found
    ITERATION_LIMIT = "iteration limit"  # an LP stopped at its iteration limit
    NUMERICAL = "numerical difficulties"  # the solver gave up on numerical trouble
    ERROR = "error"  # the solver could not run the model
    SKIPPED = "skipped"  # not solved: the model was over its size budget

    @property
    def has_solution(self) -> bool:
        """Whether the solve left a usable solution (optimal or feasible)."""
        return self in (SolverStatus.OPTIMAL, SolverStatus.FEASIBLE)

    @classmethod
    def from_highs(
        cls, model_status: Any, *, has_solution: bool = False, feasible: bool = False, bounded: bool = False
    ) -> SolverStatus:
        """The status of a highspy `HighsModelStatus`.

        `has_solution` says whether HiGHS holds a primal solution (a limit then means FEASIBLE, not
        NO_SOLUTION). "Unbounded or infeasible" is resolved by what the caller knows: a model known to
        be `feasible` is unbounded, one known to be `bounded` (e.g. costs >= 0) is infeasible.
        """
        name = getattr(model_status, "name", str(model_status))
        if name == "kUnboundedOrInfeasible":
            if feasible:
                return cls.UNBOUNDED
            return cls.INFEASIBLE if bounded else cls.INFEASIBLE_OR_UNBOUNDED
        if name in _HIGHS_LIMITS:
            return cls.FEASIBLE if has_solution else _HIGHS_LIMITS[name]
        return _HIGHS.get(name, cls.ERROR)

    @classmethod
    def from_linprog(cls, code: int) -> SolverStatus:
        """The status of `scipy.optimize.linprog`'s integer `status`."""
        return _LINPROG.get(int(code), cls.ERROR)

    @classmethod
    def from_cvxpy(cls, status: str, *, feasible: bool = False, bounded: bool = False) -> SolverStatus:
        """The status of a cvxpy `Problem.status` string ("optimal_inaccurate" counts as optimal)."""
        word = str(status).removesuffix("_inaccurate")
        if word == "infeasible_or_unbounded":
            if feasible:
                return cls.UNBOUNDED
            return cls.INFEASIBLE if bounded else cls.INFEASIBLE_OR_UNBOUNDED
        return _CVXPY.get(word, cls.ERROR)


_HIGHS = {
    "kOptimal": SolverStatus.OPTIMAL,
    "kInfeasible": SolverStatus.INFEASIBLE,
    "kUnbounded": SolverStatus.UNBOUNDED,
    "kModelEmpty": SolverStatus.OPTIMAL,  # nothing to decide: the empty solution is optimal
}
_HIGHS_LIMITS = {
    "kTimeLimit": SolverStatus.NO_SOLUTION,
    "kIterationLimit": SolverStatus.ITERATION_LIMIT,
    "kSolutionLimit": SolverStatus.NO_SOLUTION,
    "kInterrupt": SolverStatus.NO_SOLUTION,
    "kObjectiveBound": SolverStatus.NO_SOLUTION,
    "kObjectiveTarget": SolverStatus.NO_SOLUTION,
    "kUnknown": SolverStatus.NO_SOLUTION,
}
_LINPROG = {
    0: SolverStatus.OPTIMAL,
    1: SolverStatus.ITERATION_LIMIT,
    2: SolverStatus.INFEASIBLE,
    3: SolverStatus.UNBOUNDED,
    4: SolverStatus.NUMERICAL,
}
_CVXPY = {
    "optimal": SolverStatus.OPTIMAL,
    "infeasible": SolverStatus.INFEASIBLE,
    "unbounded": SolverStatus.UNBOUNDED,
    "user_limit": SolverStatus.NO_SOLUTION,
    "solver_error": SolverStatus.ERROR,
}

__all__ = ["SolverStatus"]
