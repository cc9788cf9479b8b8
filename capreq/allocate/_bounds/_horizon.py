"""The horizon and each task's time window: what every exact model and the route listing start from.

The horizon is a makespan no optimal plan exceeds: the user's deadline, a serial schedule of every
task, and, given an incumbent plan, what its objective leaves for C_t * t_u once the least energy is
paid. Per task, its earliest start (its cheapest team's latest arrival from s), its tail (the least
time from its start to u) and its latest start (horizon - tail) follow from the shortest paths.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from capreq.allocate._bounds._chain import chain_floor
from capreq.allocate._bounds._energy_floor import energy_floor
from capreq.allocate._problem import AllocationProblem
from capreq.allocate._teams import Preprocessed

EPS_S = 1e-3  # least time between two visits along an edge (the time rows ask for it)


@dataclass
class Bounds:
    """Horizon and per-task earliest/latest start times (and the chain floor they give)."""

    horizon: float
    earliest: np.ndarray  # (M,)
    latest: np.ndarray  # (M,)
    tail: np.ndarray  # (M,) least time from a task's start to u
    team_start: list[np.ndarray]  # per task, per candidate team: its earliest start
    team_tail: list[np.ndarray]  # per task, per candidate team: least start -> u time
    chain_floor: float = 0.0  # t_u lower bound from tasks that must share agents (see _chain)


def serial_horizon(problem: AllocationProblem) -> float:
    """A makespan no earliest schedule exceeds: every task in sequence with the longest legs."""
    longest_leg = float(problem.travel_time.max()) if problem.travel_time.size else 0.0
    longest_task = problem.task_time.max(axis=0).sum() if problem.n_tasks else 0.0
    return (problem.n_tasks + 1) * longest_leg + float(longest_task) + EPS_S * (problem.n_tasks + 1)


def make_bounds(
    problem: AllocationProblem, pre: Preprocessed, incumbent: float | None, energy_lb: float | None = None
) -> Bounds:
    """Horizon: the user's deadline, the serial bound, and (C_t > 0) incumbent objective / C_t.

    energy_lb, when given, is a proved lower bound on any plan's energy (e.g. an energy-only solve's
    bound); it shrinks the horizon to (incumbent - C_d * energy_lb) / C_t.
    """
    horizon = serial_horizon(problem)
    if incumbent is not None and problem.time_weight > 0:
        floor = max(energy_floor(problem, pre), energy_lb if energy_lb is not None else 0.0)
        spare = incumbent - problem.energy_weight * floor
        horizon = min(horizon, spare / problem.time_weight * (1 + 1e-6) + 1e-6)
    if problem.horizon_s is not None:
        horizon = min(horizon, problem.horizon_s)
    s, u = problem.start, problem.terminal
    team_start, team_tail = [], []
    for i, teams in enumerate(pre.teams):
        present = teams > 0
        arrive = np.where(present, pre.time_sp[:, s, i][None, :], 0.0).max(axis=1, initial=0.0)
        leave = problem.task_time[:, i] + pre.time_sp[:, i, u]
        tail = np.where(present, leave[None, :], 0.0).max(axis=1, initial=0.0)
        team_start.append(arrive)
        team_tail.append(tail)
    earliest = np.array([a.min() if len(a) else 0.0 for a in team_start])
    tail = np.array([b.min() if len(b) else 0.0 for b in team_tail])
    latest = np.maximum(horizon - tail, earliest)

    floor = chain_floor(problem, pre, earliest, tail)
    return Bounds(horizon, earliest, latest, tail, team_start, team_tail, floor)
