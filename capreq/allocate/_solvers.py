"""Run a built PuLP model with CBC or HiGHS: MIP start, time limit, threads, and the best bound."""

from __future__ import annotations

import contextlib
import os
import re
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from capreq.allocate._pulp import import_pulp
from capreq.status import SolverStatus

SOLVERS = ("cbc", "highs")
MIN_RUN_S = 1.0  # every MILP run gets at least this long, whatever its build took
# HiGHS fixes its thread pool per process: a later solve asking for another `threads` value silently
# returns nothing. The first value any solve used is remembered here and passed to every later one.
_HIGHS_THREADS: int | None = None
_BANNER_DONE = False


@dataclass
class SolveOutcome:
    """What a solver reported, solver-neutral."""

    state: SolverStatus
    objective: float
    bound: float
    seconds: float


def available_solvers() -> list[str]:
    """The solvers of SOLVERS that PuLP can run here.

    Returns
    -------
    list of str
        "cbc" and/or "highs", in that order: the values `solve_allocation` accepts as `solver`.
    """
    pulp = import_pulp()
    names = set(pulp.listSolvers(onlyAvailable=True))
    out = []
    if "PULP_CBC_CMD" in names:
        out.append("cbc")
    if "HiGHS" in names:
        out.append("highs")
    return out


def cbc_command(**options: Any) -> Any:
    """A COIN_CMD on the CBC binary bundled with PuLP (PULP_CBC_CMD is deprecated in PuLP 3.3)."""
    pulp = import_pulp()
    return pulp.COIN_CMD(path=pulp.PULP_CBC_CMD.pulp_cbc_path, **options)


def highs_threads(requested: int) -> int:
    """The thread count HiGHS will accept in this process (the first one ever used)."""
    global _HIGHS_THREADS
    if _HIGHS_THREADS is None:
        _HIGHS_THREADS = int(requested)
    return _HIGHS_THREADS


def run(
    lp: Any, solver: str, time_limit_s: float, threads: int, warm: bool, gap_rel: float = 1e-6
) -> SolveOutcome:
    """Solve lp in place (variables get values) and report state, objective and best bound."""
    if solver == "cbc":
        return _run_cbc(lp, time_limit_s, threads, warm, gap_rel)
    if solver == "highs":
        return _run_highs(lp, time_limit_s, threads, warm, gap_rel)
    raise ValueError(f"unknown solver {solver!r}; choose from {SOLVERS}")


def _run_cbc(lp: Any, time_limit_s: float, threads: int, warm: bool, gap_rel: float) -> SolveOutcome:
    """CBC through PuLP; the bound is read from CBC's log (PuLP does not return it)."""
    pulp = import_pulp()
    fd, log_path = tempfile.mkstemp(prefix="capreq-cbc-", suffix=".log")
    os.close(fd)
    try:
        cmd = cbc_command(
            msg=False,
            timeLimit=max(1.0, time_limit_s),
            threads=threads,
            warmStart=warm,
            gapRel=gap_rel,
            logPath=log_path,
            timeMode="elapsed",
        )
        began = time.perf_counter()
        lp.solve(cmd)
        seconds = time.perf_counter() - began
        with open(log_path, errors="replace") as handle:
            log = handle.read()
    finally:
        os.unlink(log_path)
    return _cbc_outcome(pulp, lp, log, seconds)


def _cbc_outcome(pulp: Any, lp: Any, log: str, seconds: float) -> SolveOutcome:
    """Map PuLP's status and CBC's 'Objective value / Lower bound' lines to an outcome."""
    status = pulp.LpStatus[lp.status]
    has_solution = lp.sol_status in (pulp.LpSolutionOptimal, pulp.LpSolutionIntegerFeasible)
    objective = float(pulp.value(lp.objective)) if has_solution else float("nan")
    found = re.search(r"Lower bound:\s*([-+0-9.eE]+)", log)
    bound = float(found.group(1)) if found else float("nan")
    if "Result - Optimal solution found" in log and has_solution:
        status = SolverStatus.OPTIMAL
    elif status == "Infeasible" or "Result - Problem proven infeasible" in log:
        status = SolverStatus.INFEASIBLE
    elif status == "Unbounded":
        status = SolverStatus.UNBOUNDED
    else:
        status = SolverStatus.FEASIBLE if has_solution else SolverStatus.NO_SOLUTION
    return outcome(status, objective, bound, seconds)


def outcome(status: SolverStatus, objective: float, bound: float, seconds: float) -> SolveOutcome:
    """The outcome of a status: a proved optimum is its own bound; without a solution, no objective."""
    if status is SolverStatus.OPTIMAL:
        return SolveOutcome(status, objective, objective, seconds)
    if status.has_solution:
        return SolveOutcome(status, objective, bound, seconds)
    if status in (SolverStatus.INFEASIBLE, SolverStatus.UNBOUNDED):
        return SolveOutcome(status, float("nan"), float("nan"), seconds)
    return SolveOutcome(status, float("nan"), bound, seconds)


@contextlib.contextmanager
def quiet_banner() -> Iterator[None]:
    """Silence the copyright banner HiGHS prints on stdout when the first Highs() is built."""
    global _BANNER_DONE
    if _BANNER_DONE:
        yield
        return
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        _BANNER_DONE = True


class _HighsWithStart:
    """pulp.HiGHS plus a MIP start (setSolution) and the dual bound, which PuLP drops."""

    def __init__(self, time_limit_s: float, threads: int, warm: bool, gap_rel: float) -> None:
        """Keep the options; threads is pinned by highs_threads()."""
        pulp = import_pulp()
        self.inner = pulp.HiGHS(
            msg=False, timeLimit=max(1.0, time_limit_s), threads=highs_threads(threads), gapRel=gap_rel
        )
        self.warm = warm
        self.time_limit_s = time_limit_s

    def solve(self, lp: Any) -> tuple[Any, Any]:
        """Build, start, run and read back; returns (highspy model status, info).

        Passing a large model to HiGHS takes seconds (more under load) that HiGHS's own clock does
        not see: the run gets what is left of the limit after it (at least MIN_RUN_S).
        """
        began = time.perf_counter()
        inner = self.inner
        with quiet_banner():
            inner.createAndConfigureSolver(lp)
        inner.buildSolverModel(lp)
        if self.warm:
            self._set_start(lp)
        left = max(MIN_RUN_S, self.time_limit_s - (time.perf_counter() - began))
        lp.solverModel.setOptionValue("time_limit", left)
        _interrupt_at(lp.solverModel, time.perf_counter() + left)
        inner.callSolver(lp)
        status, sol_status = inner.findSolutionValues(lp)
        for var in lp.variables():
            var.modified = False
        lp.assignStatus(status, sol_status)
        return lp.solverModel.getModelStatus(), lp.solverModel.getInfo()

    @staticmethod
    def _set_start(lp: Any) -> None:
        """Hand every variable's initial value to HiGHS as a MIP start."""
        import highspy  # the solver stack loads on first use, not with capreq.allocate

        variables = lp.variables()
        solution = highspy.HighsSolution()
        solution.col_value = [float(v.varValue) if v.varValue is not None else 0.0 for v in variables]
        solution.value_valid = True
        lp.solverModel.setSolution(solution)


def _interrupt_at(h: Any, deadline: float) -> None:
    """Interrupt HiGHS once the wall clock passes `deadline`, wherever it is.

    HiGHS checks its own time limit between phases: on a loaded machine a MIP root over 50,000
    route columns ran 7 s past a 4 s limit. Its interrupt callbacks run inside the simplex, IPM and
    MIP loops, so a wall-clock check there stops it within moments; an interrupted MIP keeps its
    incumbent and dual bound.
    """
    import highspy  # the solver stack loads on first use, not with capreq.allocate

    def check(_kind: int, _message: str, _out: Any, into: Any, _data: Any) -> None:
        if time.perf_counter() > deadline:
            into.user_interrupt = True

    h.setCallback(check, None)
    for kind in (
        highspy.cb.HighsCallbackType.kCallbackSimplexInterrupt,
        highspy.cb.HighsCallbackType.kCallbackIpmInterrupt,
        highspy.cb.HighsCallbackType.kCallbackMipInterrupt,
    ):
        h.startCallback(kind)


def _run_highs(lp: Any, time_limit_s: float, threads: int, warm: bool, gap_rel: float) -> SolveOutcome:
    """HiGHS in this process via highspy (pinned thread count, MIP start, dual bound)."""
    import highspy  # the solver stack loads on first use, not with capreq.allocate

    pulp = import_pulp()
    began = time.perf_counter()
    model_status, info = _HighsWithStart(time_limit_s, threads, warm, gap_rel).solve(lp)
    seconds = time.perf_counter() - began
    has_solution = info.primal_solution_status == 2 or (
        lp.sol_status in (pulp.LpSolutionOptimal, pulp.LpSolutionIntegerFeasible)
        and model_status not in (highspy.HighsModelStatus.kInfeasible,)
    )
    objective = float(info.objective_function_value) if has_solution else float("nan")
    bound = float(info.mip_dual_bound) if lp.isMIP() else objective
    # Every allocation cost is >= 0, so "unbounded or infeasible" can only mean infeasible.
    status = SolverStatus.from_highs(
        model_status, has_solution=has_solution and objective < float("inf"), bounded=True
    )
    return outcome(status, objective, bound, seconds)
