"""The makespan sweep: lower bounds on C_d * energy + C_t * makespan from a route relaxation.

Leave out synchronisation (agents of a team arriving together) and the problem falls apart into picking
one valid team per task and covering each team with single-agent routes. For a deadline b, E(b) is the
least energy of that relaxation with only routes that fit b; it is a lower bound on the energy of any
plan whose makespan is at most b, and it never grows as b grows. If the relaxation's optimum at b only
uses routes that fit a shorter deadline d, then E is constant on [d, b], so every plan with makespan in
[d, b] costs at least C_d E(b) + C_t d. Stepping b down to just below d, again and again, covers every
makespan from the horizon down to the makespan floor with such intervals. Each step solves the LP of
the relaxation (valid, slightly weaker, milliseconds even over 100,000 route columns: one HiGHS model
re-solved with new column bounds); `refine` then solves the integer program at the ends of the
lowest intervals, which raises their bounds and gives route sets to schedule as plans.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from capreq.allocate._bounds import Bounds
from capreq.allocate._decompose._columns import RouteColumn
from capreq.allocate._plans import Route
from capreq.allocate._problem import AllocationProblem
from capreq.allocate._solvers import highs_threads, quiet_banner
from capreq.allocate._teams import Preprocessed
from capreq.status import SolverStatus

STEP_S = 1e-6  # how far below a route's fit the next deadline goes
INTEGER_ROUTES = 20_000  # refine by the full integer program up to this many routes (HiGHS's MIP
# presolve over 90,000 routes ran 25 s past a 3 s time limit)
PROPOSAL_ROUTES = 3_000  # routes in a restricted integer solve for plans


@dataclass
class Interval:
    """Plans whose makespan lies in [low, high] cost at least `bound`."""

    low: float
    high: float
    bound: float
    energy: float = 0.0  # least energy of a plan in the interval (from the relaxation)
    solved: bool = False  # the window was solved exactly: its bound is final
    tries: int = 0  # window solves started on it


@dataclass
class Sweep:
    """What the sweep proved: intervals covering [floor, horizon] and the route sets it saw."""

    intervals: list[Interval]
    proposals: list[list[Route]]
    steps: int
    complete: bool  # every makespan in [floor, horizon] is covered


class RouteRelaxation:
    """min C_d * route energy: one team per task, its agents covered by routes, within the fleet."""

    def __init__(
        self,
        problem: AllocationProblem,
        pre: Preprocessed,
        bounds: Bounds,
        columns: list[RouteColumn],
        threads: int,
        integer: bool = False,
    ) -> None:
        """Build the HiGHS model (an LP unless `integer`) once; solve() only changes column bounds."""
        import highspy  # the solver stack loads on first use, not with capreq.allocate

        self.problem, self.pre, self.bounds, self.columns = problem, pre, bounds, columns
        self.threads, self.integer = threads, integer
        self._twin: RouteRelaxation | None = None
        with quiet_banner():
            self.highs = highspy.Highs()
        self.highs.setOptionValue("output_flag", False)
        self.highs.setOptionValue("threads", highs_threads(threads))
        self.route_ub = np.array(
            [min(int(pre.team_ub[c.agent_type, i]) for i in c.tasks) for c in columns], dtype=float
        )
        self.needs = np.array([c.need for c in columns], dtype=float)  # each route's least deadline
        self._fits: np.ndarray | None = None  # which routes the current column bounds allow
        self.team_needs = self._build(pre, bounds)  # least deadline of each team choice (after the routes)

    def _build(self, pre: Preprocessed, bounds: Bounds) -> np.ndarray:
        """Columns (routes, then team choices) and the choice, cover and fleet rows; the team needs."""
        import highspy  # the solver stack loads on first use, not with capreq.allocate

        problem, h = self.problem, self.highs
        n_routes = len(self.columns)
        costs = [problem.energy_weight * c.energy for c in self.columns]
        cover: dict[tuple[int, int], tuple[list[int], list[float]]] = {}
        for n, column in enumerate(self.columns):
            for i in column.tasks:
                cover.setdefault((column.agent_type, i), ([], []))[0].append(n)
                cover[column.agent_type, i][1].append(1.0)
        choice_rows: list[list[int]] = []
        team_needs: list[float] = []
        for i in map(int, np.flatnonzero(problem.needs_team())):
            members = []
            for n, team in enumerate(pre.teams[i]):
                col = n_routes + len(team_needs)
                team_needs.append(float(bounds.team_start[i][n] + bounds.team_tail[i][n]))
                members.append(col)
                for k in map(int, np.flatnonzero(team)):
                    cover.setdefault((k, i), ([], []))[0].append(col)
                    cover[k, i][1].append(-float(team[k]))
            choice_rows.append(members)
        total = n_routes + len(team_needs)
        h.addVars(total, np.zeros(total), np.concatenate([self.route_ub, np.ones(len(team_needs))]))
        h.changeColsCost(total, np.arange(total), np.array(costs + [0.0] * len(team_needs)))
        if self.integer:
            h.changeColsIntegrality(
                total, np.arange(total), np.array([highspy.HighsVarType.kInteger] * total)
            )
        for members in choice_rows:
            h.addRow(1.0, 1.0, len(members), np.array(members), np.ones(len(members)))
        for cols, coefs in cover.values():
            h.addRow(0.0, highspy.kHighsInf, len(cols), np.array(cols), np.array(coefs))
        for k in range(problem.n_types):
            mine = [n for n, c in enumerate(self.columns) if c.agent_type == k]
            if mine:
                h.addRow(
                    -highspy.kHighsInf, float(problem.fleet[k]), len(mine), np.array(mine), np.ones(len(mine))
                )
        return np.array(team_needs, dtype=float)

    def solve(self, deadline: float, seconds: float) -> tuple[str, float, float, list[Route]]:
        """(state, energy lower bound, least deadline the solution fits, routes) at this deadline.

        The LP is a slightly weaker but far cheaper bound, with no routes; its fit is that of every
        column it uses. The integer program also gives routes, and its dual bound when the time runs
        out.
        """
        import highspy  # the solver stack loads on first use, not with capreq.allocate

        h, problem = self.highs, self.problem
        self._deadline(deadline)
        # HiGHS 1.16 holds an LP to the time limit on the model's total run time, over every run
        # (a MIP to that of the one run): without the offset a long sweep's LPs stopped at once
        elapsed = 0.0 if self.integer else h.getRunTime()
        h.setOptionValue("time_limit", elapsed + max(0.1, seconds))
        h.run()
        status = h.getModelStatus()
        if status == highspy.HighsModelStatus.kInfeasible:
            return SolverStatus.INFEASIBLE, np.inf, np.inf, []
        info = h.getInfo()
        scale = max(problem.energy_weight, 1e-300)
        values = np.asarray(h.getSolution().col_value)
        if not self.integer:
            if status != highspy.HighsModelStatus.kOptimal:  # an unfinished LP proves nothing
                return SolverStatus.NO_SOLUTION, -np.inf, np.inf, []
            return (
                SolverStatus.OPTIMAL,
                float(info.objective_function_value) / scale,
                self._fit(values, 1e-9),
                [],
            )
        bound = float(info.mip_dual_bound) / scale
        if info.primal_solution_status != 2:
            return SolverStatus.NO_SOLUTION, bound, np.inf, []
        state = SolverStatus.OPTIMAL if status == highspy.HighsModelStatus.kOptimal else SolverStatus.FEASIBLE
        return state, bound, self._fit(values, 0.5), self._routes(values)

    def integer_twin(self) -> RouteRelaxation:
        """The integer program over the same routes (built once, on first use)."""
        if self.integer:
            return self
        if self._twin is None:
            self._twin = RouteRelaxation(
                self.problem, self.pre, self.bounds, self.columns, self.threads, integer=True
            )
        return self._twin

    def propose(self, deadline: float, seconds: float, keep: int = PROPOSAL_ROUTES) -> list[Route]:
        """Routes of the integer program at this deadline over the `keep` fitting routes of least LP
        reduced cost (a restricted, quick solve: a source of plans, not of bounds)."""
        began = time.perf_counter()
        if self.integer or self.solve(deadline, seconds)[0] != SolverStatus.OPTIMAL:
            return []
        reduced = np.asarray(self.highs.getSolution().col_dual)[: len(self.columns)]
        fits = np.flatnonzero(self.needs <= deadline)
        chosen = fits[np.argsort(reduced[fits], kind="stable")[:keep]]
        restricted = RouteRelaxation(
            self.problem,
            self.pre,
            self.bounds,
            [self.columns[n] for n in np.sort(chosen)],
            self.threads,
            integer=True,
        )
        return restricted.solve(deadline, seconds - (time.perf_counter() - began))[3]

    def _deadline(self, deadline: float) -> None:
        """Only routes and team choices that fit the deadline may be used (only changed bounds are set:
        over 200,000 routes, setting them all took most of a sweep step)."""
        h = self.highs
        fits = self.needs <= deadline
        changed = np.flatnonzero(fits != self._fits) if self._fits is not None else np.arange(len(fits))
        if len(changed):
            h.changeColsBounds(
                len(changed),
                changed,
                np.zeros(len(changed)),
                np.where(fits[changed], self.route_ub[changed], 0.0),
            )
        self._fits = fits
        if len(self.team_needs):
            cols = len(self.columns) + np.arange(len(self.team_needs))
            allowed = (self.team_needs <= deadline).astype(float)
            h.changeColsBounds(len(cols), cols, np.zeros(len(cols)), allowed)

    def _fit(self, values: np.ndarray, used: float) -> float:
        """The least deadline the solution fits: its routes' and its team choices' needs."""
        n = len(self.columns)
        used_needs = np.concatenate(
            [self.needs[values[:n] > used], self.team_needs[values[n : n + len(self.team_needs)] > used]]
        )
        return float(used_needs.max()) if len(used_needs) else 0.0

    def _routes(self, values: np.ndarray) -> list[Route]:
        """One route per agent of an integer solution."""
        routes: list[Route] = []
        for n in np.flatnonzero(values[: len(self.columns)] > 0.5):
            column = self.columns[n]
            routes += [(column.agent_type, column.path(self.problem)) for _ in range(round(values[n]))]
        return routes


def sweep(
    relaxation: RouteRelaxation,
    horizon: float,
    floor: float,
    incumbent: float,
    seconds: float,
    stride: float = 0.0,
) -> Sweep:
    """Step the deadline from the horizon down to the floor; stop early when the rest cannot win.

    stride > 0 steps at least that far below each fit: fewer steps, and each interval's bound is
    lower by at most C_t * stride (E only grows below the fit, the makespan is at least the low end).
    """
    problem = relaxation.problem
    cd, ct = problem.energy_weight, problem.time_weight
    ends = time.perf_counter() + seconds
    deadline, steps = horizon, 0
    intervals: list[Interval] = []
    proposals: list[list[Route]] = []
    last = 0.0  # E never shrinks as the deadline does, so the last bound holds for the rest
    while deadline >= floor:
        left = ends - time.perf_counter()
        if left <= 0:
            rest = Interval(floor, deadline, cd * last + ct * floor, last)
            return Sweep([*intervals, rest], proposals, steps, False)
        state, energy, fit, routes = relaxation.solve(deadline, left)
        steps += 1
        if state == SolverStatus.INFEASIBLE:  # no plan at all fits this deadline
            break
        energy = max(energy, last)  # a time-limited solve may prove less than the previous step did
        if not np.isfinite(fit):  # time ran out inside the solve: the bound still holds for everything below
            intervals.append(Interval(floor, deadline, cd * energy + ct * floor, energy))
            return Sweep(intervals, proposals, steps, True)
        # a time-limited solve proves E(deadline) >= energy only, and its routes' fit says nothing
        # about E lower down; step at least a chunk so one hard deadline does not eat the sweep
        if state != SolverStatus.OPTIMAL:
            fit = min(fit, deadline - 0.05 * (deadline - floor))
        below = max(fit, floor) - max(stride, STEP_S * (1.0 + fit))  # the next deadline
        intervals.append(Interval(below, deadline, cd * energy + ct * max(below, floor), energy))
        if routes:
            proposals.append(routes)
        last = energy
        if cd * energy + ct * floor >= incumbent:  # every shorter makespan costs at least as much
            intervals.append(Interval(floor, below, cd * energy + ct * floor, energy))
            break
        deadline = below
    return Sweep(intervals, proposals, steps, True)


def refine(
    relaxation: RouteRelaxation, intervals: list[Interval], incumbent: float, seconds: float
) -> list[list[Route]]:
    """Integer solves at the ends of the lowest-bound intervals: raise their bounds, collect route sets.

    Plans with makespan in [low, high] spend at least E(high) of the integer relaxation, which is at
    least the LP's. Past INTEGER_ROUTES routes only the restricted solve runs, for route sets; each
    route set is a candidate plan.
    """
    problem = relaxation.problem
    cd, ct = problem.energy_weight, problem.time_weight
    ends = time.perf_counter() + seconds
    proposals = []
    for interval in sorted(intervals, key=lambda iv: iv.bound):
        left = ends - time.perf_counter()
        if interval.bound >= incumbent or left <= 0.1:
            break
        cap = min(left, max(1.0, 0.25 * left))
        routes: list[Route] = []
        if len(relaxation.columns) <= INTEGER_ROUTES:
            state, energy, _, routes = relaxation.integer_twin().solve(interval.high, cap)
            if state == SolverStatus.INFEASIBLE:  # no plan has a makespan this short
                interval.bound, interval.solved = np.inf, True
                continue
            if np.isfinite(energy) and energy > interval.energy:
                interval.energy = energy
                interval.bound = max(interval.bound, cd * energy + ct * interval.low)
        if not routes:
            routes = relaxation.propose(interval.high, min(cap, ends - time.perf_counter()))
        if routes:
            proposals.append(routes)
    return proposals
