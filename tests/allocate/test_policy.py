"""Team policies on tiny known-answer problems: which team each picks, its evidence, the infeasible case."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from capreq.allocate import (
    PolicyInfeasibleError,
    TeamPolicy,
    apply_team_policy,
    check_plan,
    policy_report,
    scenario_config,
    solve_allocation,
    team_policy,
)
from capreq.config import example_config
from capreq.errors import ConfigError, DataError
from tests.allocate.helpers import line_problem


def _problem():
    """One task 10 m out needing 1 unit; both types hold 1; type 0 is fast, type 1 slow."""
    return line_problem([10.0], [1.0], fleet=[2, 2], speed=[1.0, 0.25], per_m=[1.0, 1.0], cap=2)


def _samples(need_fast: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """Refits in which each type holds 1 and task 0 needs need_fast[s] in refit s."""
    a = np.array([[[1.0, 1.0]]] * len(need_fast))
    b = np.array([[[v]] for v in need_fast])
    return a, b


def _team(result) -> list[int]:
    return np.asarray(result.teams)[:, 0].tolist()


def test_nominal_takes_the_fast_agent() -> None:
    result = solve_allocation(_problem(), time_limit_s=10)
    assert _team(result) == [1, 0]


def test_evidence_takes_the_trialled_team_even_when_slower() -> None:
    policy = TeamPolicy("evidence", evidence=(np.array([[0, 1]]),))  # only (0, 1) was trialled valid
    problem = apply_team_policy(_problem(), policy)
    result = solve_allocation(problem, time_limit_s=10)
    assert _team(result) == [0, 1]
    assert check_plan(problem, result) == []
    report = policy_report(problem, result, policy)
    assert report["held"] and report["policy"] == "evidence"
    assert report["teams"][0]["trialled_witness"] == "0-1"
    assert "dominates trialled valid team 0-1" in report["teams"][0]["evidence"]


def test_robust_needs_a_team_most_refits_accept() -> None:
    # in 4 of 10 refits one agent is not enough: pi(1, 0) = 0.6, pi(2, 0) = pi(1, 1) = 1
    policy = TeamPolicy("robust", robust_level=0.05, samples=_samples([1.0] * 6 + [2.0] * 4))
    problem = apply_team_policy(_problem(), policy)
    result = solve_allocation(problem, time_limit_s=10)
    assert _team(result) == [2, 0]  # two fast agents beat one fast and one slow
    report = policy_report(problem, result, policy)
    assert report["held"] and report["teams"][0]["pi"] == 1.0
    loose = TeamPolicy("robust", robust_level=0.5, samples=policy.samples)
    assert _team(solve_allocation(apply_team_policy(_problem(), loose), time_limit_s=10)) == [1, 0]


def test_no_team_meeting_the_policy_is_a_named_error() -> None:
    with pytest.raises(PolicyInfeasibleError, match=r"task 'task0'.*evidence"):
        apply_team_policy(_problem(), TeamPolicy("evidence", evidence=(np.zeros((0, 2), int),)))
    never = TeamPolicy("robust", samples=_samples([5.0] * 10))  # no team within the cap 2 reaches 5
    with pytest.raises(PolicyInfeasibleError, match=r"task 'task0'.*robust.*pi = 0.00"):
        apply_team_policy(_problem(), never)


def test_missing_inputs_and_bad_config_are_named() -> None:
    with pytest.raises(DataError, match="labels"):
        TeamPolicy("evidence")
    with pytest.raises(DataError, match=r"learning\.bootstrap"):
        TeamPolicy("robust")
    with pytest.raises(DataError, match="unknown policy"):
        TeamPolicy("lucky")
    places = {"task_locations": {"look": [15.0, 10.0], "fetch": [15.0, 20.0]}}
    with pytest.raises(ConfigError, match=r"allocation\.teams: robust needs formulation strong or arc"):
        example_config(allocation={**places, "teams": "robust", "formulation": "paper"})
    assert scenario_config(example_config(allocation={**places, "teams": "evidence"})).robust_level == 0.05


def test_team_policy_reads_the_labels_table_per_task() -> None:
    labels = pd.DataFrame(
        {
            "task": ["look", "look", "fetch"],
            "scout": [1, 2, 0],
            "lifter": [0, 0, 1],
            "valid": [False, True, True],
        }
    )
    policy = team_policy("evidence", ["scout", "lifter"], ["look", "fetch"], labels=labels)
    assert policy.evidence is not None
    assert [e.tolist() for e in policy.evidence] == [[[2, 0]], [[0, 1]]]
    assert policy.admits(np.array([[3, 0], [1, 1]]), 0).tolist() == [True, False]
