"""Team policies: which teams a plan may use beyond the model's A y >= b, and each team's evidence.

``nominal`` admits every team the model predicts valid. ``evidence`` admits a team only when it has,
of every agent type, at least as many agents as some team that was trialled and labelled valid
(with A >= 0 and every training positive accepted, such a team is also predicted valid). ``robust``
admits a team the model predicts valid that the bootstrap refits accept at least 1 - delta of the
time (pi(y) >= 1 - robust_level). All three sets are closed upwards, so their minimal teams still
suffice for an optimal plan; the policy is applied where the solvers list the minimal teams.
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import pandas as pd

from capreq.allocate._problem import AllocationProblem, AllocationResult
from capreq.errors import DataError, InfeasibleError
from capreq.space import team_id

PolicyName = Literal["nominal", "evidence", "robust"]
POLICIES: tuple[str, ...] = ("nominal", "evidence", "robust")


class PolicyInfeasibleError(InfeasibleError):
    """No team within the fleet and the size cap meets the team policy for a task (named)."""


@dataclass(frozen=True)
class TeamPolicy:
    """Which teams a plan may use, and the evidence behind each.

    Parameters
    ----------
    name : {"nominal", "evidence", "robust"}
        The policy.
    robust_level : float, default 0.05
        delta of ``robust``: admitted teams have pi(y) >= 1 - delta.
    evidence : tuple of (n_i, K) int arrays, optional
        Per task the teams trialled and labelled valid (needed by ``evidence``; reported by all).
    samples : (A (S, C, K), b (S, C, M)), optional
        The bootstrap refits (needed by ``robust``; pi is reported whenever they are given).
    tol : float, default 1e-7
        Slack on ``A^s y >= b^s``.

    Examples
    --------
    Two agent types; task 0 was trialled with (2, 0) valid; the refits need 2 or 3 of type 0:

    >>> import numpy as np
    >>> samples = (np.array([[[1.0, 0.0]]] * 4), np.array([[[2.0]], [[2.0]], [[2.0]], [[3.0]]]))
    >>> evidence = TeamPolicy("evidence", evidence=(np.array([[2, 0]]),))
    >>> evidence.admits(np.array([[2, 0], [2, 1], [1, 3]]), 0).tolist()
    [True, True, False]
    >>> robust = TeamPolicy("robust", robust_level=0.2, samples=samples)
    >>> robust.acceptance(np.array([[2, 0], [3, 0]]), 0).tolist()
    [0.75, 1.0]
    >>> robust.admits(np.array([[2, 0], [3, 0]]), 0).tolist()
    [False, True]
    """

    name: str = "nominal"
    robust_level: float = 0.05
    evidence: tuple[np.ndarray, ...] | None = None
    samples: tuple[np.ndarray, np.ndarray] | None = None
    tol: float = 1e-7

    def __post_init__(self) -> None:
        """Name a missing input or a bad level."""
        if self.name not in POLICIES:
            raise DataError(f"allocation.teams: unknown policy {self.name!r}; use one of {list(POLICIES)}")
        if not 0 < self.robust_level < 1:
            raise DataError(f"allocation.robust_level must lie in (0, 1), got {self.robust_level}")
        if self.name == "evidence" and self.evidence is None:
            raise DataError("allocation.teams: evidence needs the labels table (labels.parquet)")
        if self.name == "robust" and self.samples is None:
            raise DataError(
                "allocation.teams: robust needs the bootstrap refits (bootstrap.json); set "
                "learning.bootstrap (e.g. 200) and run the learn stage"
            )

    def acceptance(self, teams: np.ndarray, task: int) -> np.ndarray:
        """pi(y) of each team for `task`: the share of refits with ``A^s y >= b^s`` (NaN without refits)."""
        teams = np.asarray(teams, dtype=float)
        if self.samples is None:
            return np.full(len(teams), np.nan)
        a, b = self.samples
        have = np.einsum("sck,nk->snc", a, teams)
        return np.asarray(np.all(have >= b[:, None, :, task] - self.tol, axis=2).mean(axis=0), dtype=float)

    def witnesses(self, teams: np.ndarray, task: int) -> list[np.ndarray | None]:
        """Per team a trialled valid team it dominates (None when there is none or no labels)."""
        teams = np.asarray(teams)
        if self.evidence is None:
            return [None] * len(teams)
        trialled = self.evidence[task]
        out: list[np.ndarray | None] = []
        for team in teams:
            below = trialled[np.all(trialled <= team, axis=1)] if len(trialled) else trialled
            out.append(below[np.argmax(below.sum(axis=1))] if len(below) else None)
        return out

    def admits(self, teams: np.ndarray, task: int) -> np.ndarray:
        """(n,) bool: which teams the policy allows for `task` (the model's test is separate)."""
        teams = np.asarray(teams)
        if self.name == "evidence":
            return np.array([w is not None for w in self.witnesses(teams, task)], dtype=bool)
        if self.name == "robust":
            return self.acceptance(teams, task) >= 1.0 - self.robust_level - 1e-12
        return np.ones(len(teams), dtype=bool)

    def describe(self) -> str:
        """The policy in words, for reports and errors."""
        if self.name == "robust":
            n = 0 if self.samples is None else len(self.samples[0])
            return f"robust (pi(y) >= {1 - self.robust_level:g} over {n} bootstrap refits)"
        if self.name == "evidence":
            return "evidence (each team dominates a trialled team labelled valid)"
        return "nominal (the model's A y >= b)"


def team_policy(
    name: str,
    agent_types: list[str],
    task_names: list[str],
    *,
    robust_level: float = 0.05,
    labels: pd.DataFrame | None = None,
    samples: tuple[np.ndarray, np.ndarray, float] | None = None,
) -> TeamPolicy:
    """A TeamPolicy from the labels table and the bootstrap samples (either may be None).

    Parameters
    ----------
    name : {"nominal", "evidence", "robust"}
        The policy (``allocation.teams``).
    agent_types, task_names : list of str
        The config's names (the labels table's count columns and task names).
    robust_level : float, default 0.05
        ``allocation.robust_level``.
    labels : DataFrame, optional
        The labels table: task, valid and one count column per agent type.
    samples : (A, b, tol), optional
        The bootstrap refits (`capreq.learn.bootstrap_samples`).

    Returns
    -------
    TeamPolicy
    """
    evidence = None
    if labels is not None:
        missing = [c for c in ("task", "valid", *agent_types) if c not in labels.columns]
        if missing:
            raise DataError(f"labels table: missing column(s) {missing}")
        good = labels[labels["valid"].astype(bool)]
        evidence = tuple(
            good.loc[good["task"] == task, agent_types].to_numpy(dtype=np.int64).reshape(-1, len(agent_types))
            for task in task_names
        )
    pair = None if samples is None else (np.asarray(samples[0], float), np.asarray(samples[1], float))
    tol = 1e-7 if samples is None else float(samples[2])
    return TeamPolicy(name, robust_level, evidence, pair, tol)


def apply_team_policy(problem: AllocationProblem, policy: TeamPolicy) -> AllocationProblem:
    """The problem with the policy's filter on its listed teams; names a task no team can serve.

    Raises
    ------
    PolicyInfeasibleError
        When, for a task that needs a team, no team within the fleet and the size cap is both
        predicted valid and admitted; the message names the task and the best pi reached.
    """
    if policy.name == "nominal":
        return problem
    grid = _grid(problem)
    for i in np.flatnonzero(problem.needs_team()):
        valid = grid[problem.meets(grid, int(i))]
        if len(valid) and policy.admits(valid, int(i)).any():
            continue
        best = ""
        if policy.samples is not None and len(valid):
            pi = policy.acceptance(valid, int(i))
            j = int(np.argmax(pi))
            best = f"; the best valid team, {team_id(valid[j].tolist())}, has pi = {pi[j]:.2f}"
        raise PolicyInfeasibleError(
            f"task {problem.task_name(int(i))!r}: no team within the fleet and size cap "
            f"{problem.max_team_size} meets the team policy {policy.describe()}{best}"
        )
    return dataclasses.replace(problem, team_filter=policy.admits)


def policy_report(problem: AllocationProblem, result: AllocationResult, policy: TeamPolicy) -> dict[str, Any]:
    """Which policy held and each chosen team's evidence (JSON-ready, for the plan report).

    Returns
    -------
    dict
        ``policy``, ``robust_level``, ``held`` (every chosen team admitted) and ``teams``: per
        served task its team_id, ``pi`` (None without refits), ``trialled_witness`` (a trialled
        valid team it dominates, or None), ``admitted`` and ``evidence`` in words.
    """
    rows = []
    if result.has_plan:
        for i in np.flatnonzero(np.asarray(result.teams).sum(axis=0) > 0):
            team = np.asarray(result.teams)[:, i]
            pi = float(policy.acceptance(team[None], int(i))[0])
            witness = policy.witnesses(team[None], int(i))[0]
            admitted = bool(policy.admits(team[None], int(i))[0])
            rows.append(
                {
                    "task": problem.task_name(int(i)),
                    "team_id": team_id(team.tolist()),
                    "pi": None if np.isnan(pi) else pi,
                    "trialled_witness": None if witness is None else team_id(witness.tolist()),
                    "admitted": admitted,
                    "evidence": _evidence(pi, witness, policy),
                }
            )
    return {
        "policy": policy.name,
        "robust_level": policy.robust_level,
        "description": policy.describe(),
        "held": bool(result.has_plan and all(r["admitted"] for r in rows)),
        "teams": rows,
    }


def _evidence(pi: float, witness: np.ndarray | None, policy: TeamPolicy) -> str:
    """One sentence: the trialled team it dominates and its bootstrap acceptance."""
    parts = [
        "dominates trialled valid team " + team_id(witness.tolist())
        if witness is not None
        else "no trialled valid team below it"
    ]
    if not np.isnan(pi) and policy.samples is not None:
        n = len(policy.samples[0])
        parts.append(f"accepted by {round(pi * n)} of {n} refits")
    return "; ".join(parts)


def _grid(problem: AllocationProblem) -> np.ndarray:
    """Every team within the fleet and the size cap."""
    cap = problem.fleet if problem.max_team_size is None else np.minimum(problem.fleet, problem.max_team_size)
    grid = np.array(list(itertools.product(*[range(int(n) + 1) for n in cap])), dtype=np.int64)
    grid = grid.reshape(-1, problem.n_types)
    return grid if problem.max_team_size is None else grid[grid.sum(axis=1) <= problem.max_team_size]
