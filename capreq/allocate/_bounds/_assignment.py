"""The team-assignment bound: a small MILP over team choices with per-type energy and work budgets.

Leave out the routes' order and synchronisation and keep what each agent type must carry. Each task
that needs a team picks one of its minimal teams (z); a type's r_k <= n_k routes are at least its
largest team. By the half-edge count of the visit floor (capreq.allocate._bounds._visit_floor) a
type's route energy is at least sum over its visits of v_ki (half the cheapest leg in plus half the
cheapest leg out) plus, per route, half its cheapest leg out of s and into u (d_k), and every route
keeps one battery, so that energy is at most r_k E_k ("type" energy: at most E_k). The same count
over times (plus the time at the task) is the type's work, and no agent works past t_u, so the work
is at most n_k t_u. With t_u at least each chosen team's earliest start plus tail and the chain floor,
min C_d * energy + C_t * t_u over these choices bounds every plan from below; it balances the load
across types, which the fleet-wide floor cannot, and it grows with the number of team tasks.

When the MILP has no solution no plan exists: `infeasibility_proof` names the type whose batteries
(or, with a deadline, whose working time) cannot carry the visits its tasks force, or says that no
choice of teams fits every type at once.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from capreq.allocate._bounds._chain import chain_floor
from capreq.allocate._bounds._energy_floor import energy_floor
from capreq.allocate._bounds._horizon import make_bounds
from capreq.allocate._problem import TOL, AllocationProblem
from capreq.allocate._solvers import highs_threads, quiet_banner
from capreq.allocate._teams import Preprocessed
from capreq.status import SolverStatus

NAMED_TASKS = 8  # a proof lists this many of the tasks that force a type, then counts the rest
MAX_CHOICES = 20_000  # team-choice columns beyond which the bound is not built (the floor stands)


@dataclass
class AssignmentBound:
    """What the assignment MILP proved: a bound on the objective, or that no plan exists."""

    state: SolverStatus  # OPTIMAL/FEASIBLE: `bound` holds; INFEASIBLE: no plan exists; else unknown
    bound: float  # proved lower bound on C_d * energy + C_t * t_u (-inf when nothing was proved)
    energy: float  # least energy of the MILP's best choice (a diagnostic, not a bound by itself)
    makespan: float
    seconds: float
    proof: str = ""  # why no plan exists, when state is INFEASIBLE
    diagnosis: list[str] = field(default_factory=list)  # what would lift the proof (necessary changes)


@dataclass
class _Rates:
    """Per type and task the least energy and work of one visit; per type the same for one route."""

    visit_energy: np.ndarray  # (K, M)
    visit_work: np.ndarray  # (K, M)
    route_energy: np.ndarray  # (K,)
    route_work: np.ndarray  # (K,)


def visit_rates(problem: AllocationProblem) -> _Rates:
    """Half the cheapest leg in plus half the cheapest leg out, per visit and per route's depot ends."""
    m, s, u = problem.n_tasks, problem.start, problem.terminal
    used = np.flatnonzero(problem.needs_team())
    out = []
    for legs, stay in ((problem.travel_energy, None), (problem.travel_time, problem.task_time)):
        masked = legs.astype(float).copy()
        idx = np.arange(m)
        masked[:, idx, idx] = np.inf  # no leg from a task to itself
        into = np.minimum(masked[:, :m, :m].min(axis=1, initial=np.inf), masked[:, s, :m])
        leave = np.minimum(masked[:, :m, :m].min(axis=2, initial=np.inf), masked[:, :m, u])
        visit = 0.5 * (into + leave) + (stay if stay is not None else 0.0)
        ends = 0.5 * (
            masked[:, s, used].min(axis=1, initial=np.inf) + masked[:, used, u].min(axis=1, initial=np.inf)
        )
        out.append((np.where(np.isfinite(visit), visit, 0.0), np.where(np.isfinite(ends), ends, 0.0)))
    return _Rates(out[0][0], out[1][0], out[0][1], out[1][1])


def assignment_bound(
    problem: AllocationProblem, pre: Preprocessed, seconds: float, threads: int = 1
) -> AssignmentBound | None:
    """Solve the assignment MILP within `seconds`; None when it does not apply (teams not listed).

    Returns
    -------
    AssignmentBound or None
        Its `bound` is a valid lower bound whatever the MILP's state (its dual bound, -inf when it
        proved nothing); `state` INFEASIBLE proves that no plan exists, with `proof` naming why.
    """
    began = time.perf_counter()
    tasks = [int(i) for i in np.flatnonzero(problem.needs_team())]
    if (
        not (pre.team_set and pre.exact_minimal)
        or not tasks
        or sum(len(pre.teams[i]) for i in tasks) > MAX_CHOICES
    ):
        return None
    rates = visit_rates(problem)
    proof, diagnosis = type_proof(problem, pre, rates)
    if proof:  # one type alone cannot carry its forced visits: no MILP needed
        return AssignmentBound(
            SolverStatus.INFEASIBLE, np.inf, np.nan, np.nan, time.perf_counter() - began, proof, diagnosis
        )
    state, bound, energy, makespan = _solve(problem, pre, tasks, rates, seconds, threads)
    proof = ""
    if state == SolverStatus.INFEASIBLE:
        proof, diagnosis = _joint_proof(problem, pre, tasks, seconds, threads)
    return AssignmentBound(state, bound, energy, makespan, time.perf_counter() - began, proof, diagnosis)


def _joint_proof(
    problem: AllocationProblem, pre: Preprocessed, tasks: list[int], seconds: float, threads: int
) -> tuple[str, list[str]]:
    """Why the assignment MILP has no solution: the limit whose removal gives it one."""
    rates = visit_rates(problem)

    def solvable(changed: AllocationProblem) -> bool:
        return _solve(changed, pre, tasks, rates, seconds, threads)[0] != SolverStatus.INFEASIBLE

    roomy = np.full(problem.n_types, float(problem.travel_energy.sum()) + 1.0)  # finite: a row coefficient
    head = "infeasible, proved; binding:"
    if problem.horizon_s is not None and solvable(dataclasses.replace(problem, horizon_s=None)):
        fastest = dataclasses.replace(problem, horizon_s=None, energy_weight=0.0, time_weight=1.0)
        least = _solve(fastest, pre, tasks, rates, seconds, threads)[1]  # the least t_u it allows
        later = f"a deadline of at least {least:.1f} s" if np.isfinite(least) else "a later deadline"
        return (
            f"{head} the mission deadline horizon_s = {problem.horizon_s:g} s (no choice of minimal teams "
            "fits it: each team's earliest start plus the least time to the depot, the chains of tasks "
            "that share agents, or a type's work)",
            [f"{later} (necessary, not sufficient)"],
        )
    if not solvable(dataclasses.replace(problem, energy_limit=roomy)):
        limit = f"horizon_s = {problem.horizon_s:g} s" if problem.horizon_s is not None else "the fleet"
        return f"{head} the mission deadline {limit}, even with unlimited batteries", []
    alone = []
    for k in range(problem.n_types):
        limits = problem.energy_limit.copy()
        limits[k] = roomy[k]
        if solvable(dataclasses.replace(problem, energy_limit=limits)):
            alone.append(problem.type_name(k))
    which = f"; raising the battery of {' or '.join(alone)} alone lifts this proof" if alone else ""
    return (
        f"{head} the energy limits of the agent types together (no choice of minimal teams fits every "
        f"type's batteries: each visit costs at least half its cheapest legs in and out){which}",
        [f"{name}: a larger battery (necessary, not sufficient)" for name in alone],
    )


def type_proof(problem: AllocationProblem, pre: Preprocessed, rates: _Rates) -> tuple[str, list[str]]:
    """A sentence naming a type whose forced visits overrun its fleet's batteries or the deadline.

    A task forces c_ki agents of type k when every minimal team holds at least that many. Those
    visits cost at least sum c_ki v_ki energy, which n_k routes of battery E_k (each paying d_k at the
    depot) cannot carry when it exceeds n_k (E_k - d_k); with a deadline H their work must fit n_k H.
    """
    tasks = [int(i) for i in np.flatnonzero(problem.needs_team())]
    forced = np.zeros((problem.n_types, problem.n_tasks), dtype=np.int64)
    for i in tasks:
        forced[:, i] = pre.teams[i].min(axis=0)
    proofs, diagnosis = [], []
    for k in range(problem.n_types):
        mine = np.flatnonzero(forced[k])
        if not len(mine):
            continue
        n_k, name = int(problem.fleet[k]), problem.type_name(k)
        names = ", ".join(f"{problem.task_name(int(i))} x{int(forced[k, i])}" for i in mine[:NAMED_TASKS])
        names += f" and {len(mine) - NAMED_TASKS} more" if len(mine) > NAMED_TASKS else ""
        need = float(forced[k] @ rates.visit_energy[k])
        if problem.energy_model == "agent":
            capacity = n_k * (float(problem.energy_limit[k]) - float(rates.route_energy[k]))
        else:
            capacity = float(problem.energy_limit[k]) - max(1, int(forced[k].max())) * float(
                rates.route_energy[k]
            )
        agents = f"{n_k} agent{'s' if n_k != 1 else ''}"
        if need > capacity * (1 + TOL) + TOL:
            kind = "per-agent" if problem.energy_model == "agent" else "per-type"
            proofs.append(
                f"the {kind} energy limit of {name} ({problem.energy_limit[k]:g}): its tasks [{names}] "
                f"need at least {need:.1f} energy on their visits, its {agents} carry at most {capacity:.1f}"
            )
            diagnosis.append(_battery_fix(problem, k, need, rates))
        if problem.horizon_s is not None:
            work = float(forced[k] @ rates.visit_work[k]) + float(rates.route_work[k])
            if work > n_k * problem.horizon_s * (1 + TOL) + TOL:
                proofs.append(
                    f"the mission deadline horizon_s = {problem.horizon_s:g} s: {name}'s tasks [{names}] "
                    f"need at least {work:.1f} s of work, its {agents} give at most "
                    f"{n_k * problem.horizon_s:.1f} s within it"
                )
                diagnosis.append(
                    f"{name}: a deadline of at least {work / n_k:.1f} s or at least "
                    f"{int(np.ceil(work / problem.horizon_s))} agents (necessary, not sufficient)"
                )
    if not proofs:
        return "", []
    return "infeasible, proved; binding: " + "; ".join(proofs), diagnosis


def _battery_fix(problem: AllocationProblem, k: int, need: float, rates: _Rates) -> str:
    """What the proof asks of type k's battery or fleet (a necessary change, not a sufficient one)."""
    name, n_k = problem.type_name(k), int(problem.fleet[k])
    if problem.energy_model == "type":
        budget = need + rates.route_energy[k]
        return f"{name}: a type budget of at least {budget:.1f} (necessary, not sufficient)"
    battery = need / max(n_k, 1) + float(rates.route_energy[k])
    spare = float(problem.energy_limit[k]) - float(rates.route_energy[k])
    more = f" or at least {int(np.ceil(need / spare))} agents" if spare > 0 else ""
    return f"{name}: a battery of at least {battery:.1f}{more} (necessary, not sufficient)"


def _solve(
    problem: AllocationProblem,
    pre: Preprocessed,
    tasks: list[int],
    rates: _Rates,
    seconds: float,
    threads: int,
) -> tuple[SolverStatus, float, float, float]:
    """(state, proved bound, energy, makespan) of the assignment MILP by HiGHS."""
    import highspy  # the solver stack loads on first use, not with capreq.allocate

    n_types, inf = problem.n_types, highspy.kHighsInf
    bounds = make_bounds(problem, pre, None)
    least_t = max(chain_floor(problem, pre, bounds.earliest, bounds.tail), 0.0)
    with quiet_banner():
        h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("threads", highs_threads(threads))
    h.setOptionValue("time_limit", max(0.05, seconds))
    # columns: z (one per task and minimal team), r_k (routes per type), energy, t_u
    choices = [(i, n) for i in tasks for n in range(len(pre.teams[i]))]
    n_z = len(choices)
    r0, e_col, t_col = n_z, n_z + n_types, n_z + n_types + 1
    total = t_col + 1
    t_high = problem.horizon_s if problem.horizon_s is not None else inf
    lower = np.zeros(total)
    lower[e_col], lower[t_col] = energy_floor(problem, pre), least_t
    upper = np.concatenate([np.ones(n_z), problem.fleet.astype(float), [inf, t_high]])
    h.addVars(total, lower, upper)
    cost = np.zeros(total)
    cost[e_col], cost[t_col] = problem.energy_weight, problem.time_weight
    h.changeColsCost(total, np.arange(total), cost)
    integer = np.arange(t_col - 1)  # z and r are integer, energy and t_u continuous
    h.changeColsIntegrality(len(integer), integer, np.array([highspy.HighsVarType.kInteger] * len(integer)))
    team = {(i, n): pre.teams[i][n] for i, n in choices}
    col_of = {c: j for j, c in enumerate(choices)}
    for i in tasks:  # one team per task
        cols = [col_of[i, n] for n in range(len(pre.teams[i]))]
        h.addRow(1.0, 1.0, len(cols), np.array(cols), np.ones(len(cols)))
    for i in tasks:  # routes of a type hold its largest team; t_u >= the team's earliest start + tail
        for k in range(n_types):
            cols = [col_of[i, n] for n in range(len(pre.teams[i])) if pre.teams[i][n, k] > 0]
            if cols:
                coefs = [
                    float(pre.teams[i][n, k]) for n in range(len(pre.teams[i])) if pre.teams[i][n, k] > 0
                ]
                h.addRow(-inf, 0.0, len(cols) + 1, np.array([*cols, r0 + k]), np.array([*coefs, -1.0]))
        cols = [col_of[i, n] for n in range(len(pre.teams[i]))]
        reach = bounds.team_start[i] + bounds.team_tail[i]
        h.addRow(0.0, inf, len(cols) + 1, np.array([*cols, t_col]), np.array([*(-reach), 1.0]))
    energy_coef = {e_col: -1.0}  # energy >= every type's visits and depot ends (one entry per column)
    for k in range(n_types):
        cols = [j for j, c in enumerate(choices) if team[c][k] > 0]
        e_coef = [float(team[choices[j]][k] * rates.visit_energy[k, choices[j][0]]) for j in cols]
        w_coef = [float(team[choices[j]][k] * rates.visit_work[k, choices[j][0]]) for j in cols]
        for j, value in zip(cols, e_coef, strict=True):
            energy_coef[j] = energy_coef.get(j, 0.0) + value
        energy_coef[r0 + k] = float(rates.route_energy[k])
        if problem.energy_model == "agent":  # visits + depot ends <= r_k batteries
            battery = float(rates.route_energy[k] - problem.energy_limit[k])
            h.addRow(-inf, 0.0, len(cols) + 1, np.array([*cols, r0 + k]), np.array([*e_coef, battery]))
        else:  # all of the type's routes within its one budget
            h.addRow(
                -inf,
                float(problem.energy_limit[k]),
                len(cols) + 1,
                np.array([*cols, r0 + k]),
                np.array([*e_coef, float(rates.route_energy[k])]),
            )
        work = [*w_coef, float(rates.route_work[k]), -float(problem.fleet[k])]
        h.addRow(-inf, 0.0, len(cols) + 2, np.array([*cols, r0 + k, t_col]), np.array(work))
    h.addRow(-inf, 0.0, len(energy_coef), np.array(list(energy_coef)), np.array(list(energy_coef.values())))
    h.run()
    status = h.getModelStatus()
    if status == highspy.HighsModelStatus.kInfeasible:
        return SolverStatus.INFEASIBLE, np.inf, np.nan, np.nan
    info = h.getInfo()
    bound = float(info.mip_dual_bound)
    if not np.isfinite(bound):
        return SolverStatus.NO_SOLUTION, -np.inf, np.nan, np.nan
    if info.primal_solution_status != 2:
        return SolverStatus.NO_SOLUTION, bound, np.nan, np.nan
    values = np.asarray(h.getSolution().col_value)
    state = SolverStatus.OPTIMAL if status == highspy.HighsModelStatus.kOptimal else SolverStatus.FEASIBLE
    return state, bound, float(values[e_col]), float(values[t_col])
