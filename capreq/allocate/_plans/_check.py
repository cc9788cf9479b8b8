"""An independent plan checker: it reads only the problem and the result, never the MILP."""

from __future__ import annotations

import itertools

import numpy as np

from capreq.allocate._plans._schedule import route_energy, route_finish
from capreq.allocate._problem import AllocationProblem, AllocationResult

REL = 1e-5  # relative tolerance on times, energies and the objective (solver round-off)


def check_plan(problem: AllocationProblem, result: AllocationResult) -> list[str]:
    """Violations of the plan in `result`; [] when teams, routes, times, energy and objective agree.

    The checker reads only the problem and the result, never a solver's model: every route runs
    from s to u through known tasks at most once within the fleet; the teams are what the routes
    bring and meet the requirements and the team cap; every leg arrives before its task starts
    (and before the makespan at u); every agent (or type) stays within its energy limit; and the
    reported makespan and objective are what the routes give. Times, energies and the objective are
    compared with a relative tolerance of 1e-5.

    Parameters
    ----------
    problem : AllocationProblem
        The problem the plan was made for.
    result : AllocationResult
        The plan to check (from `solve_allocation`, allocation_report.json or anywhere else).

    Returns
    -------
    list of str
        One sentence per violation, naming the route, task or agent type; [] for a valid plan. A
        result without a plan gives a single sentence naming its status.

    Examples
    --------
    Two agents serve a task 10 m from the depot that needs both (nodes: task, s, u):

    >>> import dataclasses
    >>> import numpy as np
    >>> from capreq.allocate import AllocationProblem, AllocationResult
    >>> legs = np.array([[[0.0, 10.0, 10.0], [10.0, 0.0, 0.0], [10.0, 0.0, 0.0]]])
    >>> problem = AllocationProblem(
    ...     [[1.0]], [[2.0]], [3], legs, [[5.0]], legs, [100.0], agent_types=("scout",), task_names=("look",)
    ... )
    >>> result = AllocationResult(
    ...     "optimal", 65.0, 65.0, 0.0, 0.03, np.array([[2]]), [(0, [1, 0, 2]), (0, [1, 0, 2])],
    ...     np.array([10.0]), 25.0, energy=40.0,
    ... )
    >>> check_plan(problem, result)
    []
    >>> check_plan(problem, dataclasses.replace(result, routes=[(0, [1, 0, 2])]))
    ['task look: team says 2 scout, routes bring 1', 'objective 65 but the routes give 45']
    """
    if not result.has_plan:
        return [f"result has status {result.status.value!r} and no plan"]
    issues: list[str] = []
    teams = np.asarray(result.teams)
    start = np.asarray(result.start_times, dtype=float)
    if teams.shape != (problem.n_types, problem.n_tasks):
        return [f"teams has shape {teams.shape}, expected {(problem.n_types, problem.n_tasks)}"]
    if start.shape != (problem.n_tasks,):
        return [f"start_times has shape {start.shape}, expected ({problem.n_tasks},)"]
    issues += _check_routes(problem, result.routes)
    if issues:
        return issues
    issues += _check_teams(problem, result.routes, teams)
    issues += _check_times(problem, result, start)
    issues += _check_energy(problem, result.routes)
    issues += _check_objective(problem, result)
    return issues


def _close(a: float, b: float) -> bool:
    """a <= b up to the relative tolerance."""
    return a <= b + REL * max(1.0, abs(a), abs(b))


def _check_routes(problem: AllocationProblem, routes: list) -> list[str]:
    """Every route starts at s, ends at u, visits known tasks at most once, and the fleet suffices."""
    s, u = problem.start, problem.terminal
    issues = []
    used = np.zeros(problem.n_types, dtype=int)
    for n, (k, path) in enumerate(routes):
        if not 0 <= k < problem.n_types:
            issues.append(f"route {n}: unknown agent type {k}")
            continue
        used[k] += 1
        if len(path) < 2 or path[0] != s or path[-1] != u:
            issues.append(f"route {n} ({problem.type_name(k)}): must run from s ({s}) to u ({u}), got {path}")
            continue
        inner = path[1:-1]
        if any(not 0 <= t < problem.n_tasks for t in inner):
            issues.append(f"route {n}: visits a node that is not a task: {path}")
        elif len(set(inner)) != len(inner):
            issues.append(f"route {n}: visits a task twice: {path}")
    for k in map(int, np.flatnonzero(used > problem.fleet)):
        issues.append(f"{used[k]} routes of {problem.type_name(k)} but the fleet has {problem.fleet[k]}")
    return issues


def _check_teams(problem: AllocationProblem, routes: list, teams: np.ndarray) -> list[str]:
    """Teams are what the routes bring, meet their requirements (problem.team_capability) and the size cap."""
    issues = []
    brought = np.zeros_like(teams)
    for k, path in routes:
        for t in path[1:-1]:
            brought[k, t] += 1
    for k, i in np.argwhere(brought != teams):
        issues.append(
            f"task {problem.task_name(i)}: team says {teams[k, i]} {problem.type_name(k)}, "
            f"routes bring {brought[k, i]}"
        )
    for i in range(problem.n_tasks):
        have = problem.team_capability(teams[:, i])
        for c in map(int, np.flatnonzero(have < problem.requirements[:, i] - problem.tol)):
            issues.append(
                f"task {problem.task_name(i)}: {problem.capability_name(c)} {have[c]:g} "
                f"< required {problem.requirements[c, i]:g}"
            )
        if problem.max_team_size is not None and teams[:, i].sum() > problem.max_team_size:
            issues.append(
                f"task {problem.task_name(i)}: team of {teams[:, i].sum()} "
                f"exceeds the size cap {problem.max_team_size}"
            )
    return issues


def _check_times(problem: AllocationProblem, result: AllocationResult, start: np.ndarray) -> list[str]:
    """Along every route each leg fits: arrive before the task starts, leave after it ends."""
    s, u = problem.start, problem.terminal
    issues = []
    for n, (k, path) in enumerate(result.routes):
        clock = 0.0
        for a, b in itertools.pairwise(path):
            if a != s:
                clock = start[a] + problem.task_time[k, a]
            arrive = clock + problem.travel_time[k, a, b]
            due = result.makespan if b == u else start[b]
            if not np.isfinite(due) or not _close(arrive, due):
                issues.append(
                    f"route {n} ({problem.type_name(k)}): arrives at "
                    f"{problem.node_name(b)} at {arrive:.6g} s, after its time {due:.6g} s"
                )
    if problem.horizon_s is not None and not _close(result.makespan, problem.horizon_s):
        issues.append(f"makespan {result.makespan:.6g} s exceeds the horizon {problem.horizon_s:g} s")
    return issues


def _check_energy(problem: AllocationProblem, routes: list) -> list[str]:
    """Each agent (energy_model 'agent') or each type in total ('type') within its energy limit."""
    issues = []
    totals = np.zeros(problem.n_types)
    for n, (k, path) in enumerate(routes):
        energy = route_energy(problem, k, path)
        totals[k] += energy
        if problem.energy_model == "agent" and not _close(energy, problem.energy_limit[k]):
            issues.append(
                f"route {n} ({problem.type_name(k)}): energy {energy:.6g} "
                f"exceeds the agent limit {problem.energy_limit[k]:g}"
            )
    if problem.energy_model == "type":
        for k in range(problem.n_types):
            if not _close(totals[k], problem.energy_limit[k]):
                issues.append(
                    f"{problem.type_name(k)}: total energy {totals[k]:.6g} "
                    f"exceeds the type limit {problem.energy_limit[k]:g}"
                )
    return issues


def _check_objective(problem: AllocationProblem, result: AllocationResult) -> list[str]:
    """The reported objective equals C_d * energy + C_t * t_u recomputed from the routes."""
    finish = max((route_finish(problem, k, p, result.start_times) for k, p in result.routes), default=0.0)
    energy = sum(route_energy(problem, k, p) for k, p in result.routes)
    objective = problem.energy_weight * energy + problem.time_weight * result.makespan
    issues = []
    if not _close(finish, result.makespan):
        issues.append(f"makespan {result.makespan:.6g} s is before the last arrival at u ({finish:.6g} s)")
    if abs(objective - result.objective) > REL * max(1.0, abs(objective)):
        issues.append(f"objective {result.objective:.6g} but the routes give {objective:.6g}")
    return issues
