"""Team policies on tiny known-answer problems: which team each picks, its evidence, the infeasible case."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from capreq.allocate import (
    AllocationResult,
    PolicyInfeasibleError,
    TeamPolicy,
    apply_team_policy,
    check_plan,
    policy_report,
    scenario_config,
    solve_allocation,
    team_policy,
)
from capreq.allocate._policy import _grid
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


# ---- each rule of the policies on its own (known answers a one-line bug would change) ----------
def _plan(teams: list[list[int]], status: str = "feasible") -> AllocationResult:
    """A result carrying only teams (K, M): what policy_report reads."""
    n_tasks = len(teams[0])
    return AllocationResult(status, 1.0, 1.0, 0.0, 0.0, np.array(teams), [], np.zeros(n_tasks), 1.0)


def test_the_robust_level_lies_strictly_between_zero_and_one() -> None:
    for level in (0.0, 1.0, -0.1, 1.5):
        with pytest.raises(DataError, match=rf"allocation.robust_level must lie in \(0, 1\), got {level}"):
            TeamPolicy("nominal", robust_level=level)
    assert TeamPolicy("nominal", robust_level=0.999).robust_level == 0.999
    with pytest.raises(
        DataError, match=r"unknown policy 'lucky'; use one of \['nominal', 'evidence', 'robust'\]"
    ):
        TeamPolicy("lucky")
    with pytest.raises(DataError, match=r"evidence needs the labels table \(labels.parquet\)"):
        TeamPolicy("evidence")
    with pytest.raises(DataError, match=r"set learning.bootstrap \(e.g. 200\) and run the learn stage"):
        TeamPolicy("robust")


def test_acceptance_is_the_share_of_refits_meeting_every_capability_within_tol() -> None:
    # two capabilities; refit 0 needs (2, 1), refit 1 needs (2, 2); each type holds one of each
    a = np.array([[[1.0, 1.0], [1.0, 0.0]]] * 2)
    b = np.array([[[2.0, 5.0], [1.0, 5.0]], [[2.0, 5.0], [2.0, 5.0]]])
    policy = TeamPolicy("robust", samples=(a, b), tol=0.01)
    assert policy.acceptance(np.array([[1, 1], [2, 0], [0, 2], [1.995, 0]]), 0).tolist() == [
        0.5,
        1.0,
        0.0,
        1.0,
    ]
    assert policy.acceptance(np.array([[1.98, 0]]), 0).tolist() == [0.0]  # 1.98 < 2 - 0.01
    assert policy.acceptance(np.array([[2, 0]]), 1).tolist() == [0.0]  # task 1 needs 5
    assert np.isnan(TeamPolicy("nominal").acceptance(np.array([[1, 0], [0, 1]]), 0)).tolist() == [True, True]


def test_robust_admits_a_team_accepted_by_exactly_one_minus_delta_of_the_refits() -> None:
    policy = TeamPolicy("robust", robust_level=0.25, samples=_samples([1.0, 1.0, 1.0, 2.0]))
    assert policy.admits(np.array([[1, 0], [0, 2], [0, 0]]), 0).tolist() == [True, True, False]
    strict = TeamPolicy("robust", robust_level=0.2, samples=policy.samples)
    assert strict.admits(np.array([[1, 0], [0, 2]]), 0).tolist() == [False, True]
    assert TeamPolicy("nominal").admits(np.array([[0, 0], [5, 5]]), 0).tolist() == [True, True]


def test_the_witness_is_the_largest_trialled_valid_team_below() -> None:
    policy = TeamPolicy("evidence", evidence=(np.array([[1, 0], [2, 1], [0, 3]]), np.zeros((0, 2), int)))
    found = policy.witnesses(np.array([[2, 1], [3, 3], [0, 2], [1, 0]]), 0)
    assert [None if w is None else w.tolist() for w in found] == [[2, 1], [2, 1], None, [1, 0]]
    assert policy.witnesses(np.array([[5, 5]]), 1) == [None]
    assert policy.admits(np.array([[5, 5]]), 1).tolist() == [False]
    assert TeamPolicy("nominal").witnesses(np.array([[1, 0], [0, 1]]), 0) == [None, None]


def test_each_policy_describes_itself() -> None:
    assert TeamPolicy("nominal").describe() == "nominal (the model's A y >= b)"
    evidence = TeamPolicy("evidence", evidence=(np.array([[1, 0]]),))
    assert evidence.describe() == "evidence (each team dominates a trialled team labelled valid)"
    robust = TeamPolicy("robust", robust_level=0.1, samples=_samples([1.0] * 7))
    assert robust.describe() == "robust (pi(y) >= 0.9 over 7 bootstrap refits)"


def test_team_policy_names_missing_columns_and_passes_the_refits_and_level() -> None:
    labels = pd.DataFrame({"task": ["look"], "scout": [1], "valid": [1]})
    with pytest.raises(DataError, match=r"labels table: missing column\(s\) \['lifter'\]"):
        team_policy("evidence", ["scout", "lifter"], ["look"], labels=labels)
    labels = labels.assign(lifter=[2.0], valid=[1])  # an integer valid column counts as bool
    a, b = np.array([[[2, 1]]] * 2), np.array([[[3]], [[4]]])  # integer refits: read as float
    policy = team_policy(
        "robust", ["scout", "lifter"], ["look", "fetch"], robust_level=0.3, labels=labels, samples=(a, b, 0.5)
    )
    assert policy.name == "robust" and policy.robust_level == 0.3 and policy.tol == 0.5
    assert policy.evidence is not None and [e.shape for e in policy.evidence] == [(1, 2), (0, 2)]
    assert policy.evidence[0].tolist() == [[1, 2]] and policy.evidence[0].dtype == np.int64
    assert policy.samples is not None
    assert policy.samples[0].tolist() == a.tolist() and policy.samples[1].tolist() == b.tolist()
    assert policy.samples[0].dtype == float and policy.samples[1].dtype == float
    # A y = 3 meets 3 - 0.5 but not 4 - 0.5; A y = 4 meets both
    assert policy.acceptance(np.array([[1.5, 0], [2, 0]]), 0).tolist() == [0.5, 1.0]
    plain = team_policy("nominal", ["scout", "lifter"], ["look"])
    assert plain.evidence is None and plain.samples is None and plain.tol == 1e-7


def test_apply_team_policy_skips_tasks_that_need_no_team_and_names_the_best_team() -> None:
    problem = line_problem([10.0, 20.0], [1.0, 0.0], fleet=[2, 1], speed=[1.0, 1.0], per_m=[1.0, 1.0], cap=2)
    assert apply_team_policy(problem, TeamPolicy("nominal")) is problem
    evidence = TeamPolicy("evidence", evidence=(np.array([[0, 1]]), np.zeros((0, 2), int)))
    applied = apply_team_policy(problem, evidence)  # task 1 needs nothing: no witness wanted there
    assert applied.team_filter is not None
    assert applied.team_filter(np.array([[1, 0], [1, 1]]), 0).tolist() == [False, True]
    # refits: task 0 needs 2 in three of four refits; (1, 1) and (2, 0) reach pi = 1 under cap 2 ...
    robust = TeamPolicy("robust", samples=_samples([2.0, 2.0, 2.0, 1.0]))
    assert apply_team_policy(problem, robust).team_filter is not None
    # ... and under cap 1 the best is a single agent, (0, 1) (the first of the ties), at pi = 0.25
    single = line_problem([10.0], [1.0], fleet=[2, 1], speed=[1.0, 1.0], per_m=[1.0, 1.0], cap=1)
    with pytest.raises(PolicyInfeasibleError) as caught:
        apply_team_policy(single, robust)
    assert str(caught.value) == (
        "task 'task0': no team within the fleet and size cap 1 meets the team policy robust "
        "(pi(y) >= 0.95 over 4 bootstrap refits); the best valid team, 0-1, has pi = 0.25"
    )
    with pytest.raises(PolicyInfeasibleError) as caught:
        apply_team_policy(single, TeamPolicy("evidence", evidence=(np.zeros((0, 2), int),)))
    assert str(caught.value).endswith("labelled valid)")  # no refits: no best pi


def test_the_policy_report_gives_each_served_teams_evidence() -> None:
    problem = line_problem(
        [10.0, 20.0, 30.0], [1.0, 1.0, 0.0], fleet=[2, 2], speed=[1.0] * 2, per_m=[1.0] * 2
    )
    samples = (np.array([[[1.0, 1.0]]] * 4), np.array([[[1.0, 2.0, 0.0]]] * 3 + [[[2.0, 2.0, 0.0]]]))
    policy = TeamPolicy(
        "robust",
        robust_level=0.3,
        evidence=(np.array([[1, 0]]), np.zeros((0, 2), int), np.zeros((0, 2), int)),
        samples=samples,
    )
    report = policy_report(problem, _plan([[1, 1, 0], [0, 1, 0]]), policy)
    assert report == {
        "policy": "robust",
        "robust_level": 0.3,
        "description": "robust (pi(y) >= 0.7 over 4 bootstrap refits)",
        "held": True,
        "teams": [
            {
                "task": "task0",
                "team_id": "1-0",
                "pi": 0.75,
                "trialled_witness": "1-0",
                "admitted": True,
                "evidence": "dominates trialled valid team 1-0; accepted by 3 of 4 refits",
            },
            {
                "task": "task1",
                "team_id": "1-1",
                "pi": 1.0,
                "trialled_witness": None,
                "admitted": True,
                "evidence": "no trialled valid team below it; accepted by 4 of 4 refits",
            },
        ],
    }
    strict = dataclasses.replace(policy, robust_level=0.2)
    report = policy_report(problem, _plan([[1, 1, 0], [0, 1, 0]]), strict)
    assert not report["held"] and [r["admitted"] for r in report["teams"]] == [False, True]
    assert policy_report(problem, _plan([[1, 1, 0], [0, 1, 0]], "infeasible"), policy)["held"] is False
    assert policy_report(problem, _plan([[1, 1, 0], [0, 1, 0]], "infeasible"), policy)["teams"] == []


def test_the_policy_report_without_refits_has_no_pi() -> None:
    problem = line_problem([10.0], [1.0], fleet=[2, 2], speed=[1.0] * 2, per_m=[1.0] * 2)
    row = policy_report(problem, _plan([[1], [0]]), TeamPolicy("nominal"))["teams"][0]
    assert row["pi"] is None and row["admitted"] and row["evidence"] == "no trialled valid team below it"


def test_the_grid_lists_every_team_within_the_fleet_and_the_size_cap() -> None:
    capped = line_problem([10.0], [1.0], fleet=[2, 3], speed=[1.0] * 2, per_m=[1.0] * 2, cap=2)
    assert _grid(capped).tolist() == [[0, 0], [0, 1], [0, 2], [1, 0], [1, 1], [2, 0]]
    free = line_problem([10.0], [1.0], fleet=[1, 2], speed=[1.0] * 2, per_m=[1.0] * 2)
    assert _grid(free).tolist() == [[0, 0], [0, 1], [0, 2], [1, 0], [1, 1], [1, 2]]
    assert _grid(free).dtype == np.int64
