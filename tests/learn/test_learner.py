"""CapabilityLearner: hand-solved LPs, reduction exactness, backend agreement, named errors."""

from __future__ import annotations

import types

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from capreq import CapabilityLearner
from capreq.errors import DataError, InfeasibleError, NotFittedError, UnboundedError
from capreq.experiment._synthetic import CaseSpec, make_ground_truth
from capreq.learn import _learner as learn_module
from capreq.learn import _reduce as learn_reduce
from capreq.learn._learner import NoCapableTypeError, NoPositiveTeamError
from capreq.learn._reduce import _minimal_by_sorting, pareto_minimal
from capreq.model import CapabilityModel, predict_valid

ONE_CAP = np.array([[True, True]])
ONE_TASK = np.array([[True]])
# Positives (1,0) and (0,2), negative (0,1): max b + 0.25 min(a1, a2) s.t. a1 >= b, 2 a2 >= b,
# a1 + a2 = 1. On a1 = 2/3 both rows bind: b = 2/3, min a = 1/3, objective 2/3 + 1/12 = 3/4.
TINY_TEAMS = np.array([[1, 0], [0, 2], [0, 1]])
TINY_TASKS = np.array([0, 0, 0])
TINY_VALID = np.array([True, True, False])


@pytest.mark.parametrize("backend", ["highs", "cvxpy"])
def test_tiny_known_answer(backend: str) -> None:
    learner = CapabilityLearner(ONE_CAP, ONE_TASK, backend=backend).fit(TINY_TEAMS, TINY_TASKS, TINY_VALID)
    np.testing.assert_allclose(learner.capabilities_, [[2 / 3, 1 / 3]], atol=1e-7)
    np.testing.assert_allclose(learner.requirements_, [[2 / 3]], atol=1e-7)
    np.testing.assert_allclose(learner.objective_, [0.75], atol=1e-7)
    assert learner.status_ == ["optimal"]
    assert learner.negatives_accepted_ == 0  # (0,1) gives 1/3 < 2/3
    assert learner.predict(TINY_TEAMS, TINY_TASKS).tolist() == [True, True, False]


def test_sparse_known_answer_two_capabilities() -> None:
    # cap 0 only on type 0 -> a = (1, 0), b_00 = min y_0 over task-0 positives = 2; b_01 fixed 0.
    # cap 1 on both types, required by task 1 whose only positive is (1, 1): y.a = 1 for every a,
    # so b_11 = 1 and the min term picks a = (1/2, 1/2).
    cap_mask = np.array([[True, False], [True, True]])
    req_mask = np.array([[True, False], [False, True]])
    teams = np.array([[2, 0], [3, 1], [1, 1], [0, 1]])
    tasks = np.array([0, 0, 1, 1])
    valid = np.array([True, True, True, False])
    learner = CapabilityLearner(cap_mask, req_mask).fit(teams, tasks, valid)
    np.testing.assert_allclose(learner.capabilities_, [[1, 0], [0.5, 0.5]], atol=1e-7)
    np.testing.assert_allclose(learner.requirements_, [[2, 0], [0, 1]], atol=1e-7)
    np.testing.assert_allclose(learner.objective_, [0.5 * 2 + 0.25, 0.5 * 1 + 0.25 * 0.5], atol=1e-7)
    # (0, 1) for task 1: cap 1 gives 1/2 < 1, rejected.
    assert learner.negatives_accepted_ == 0
    assert learner.info_["rows"] == [1, 1]  # (3,1) dominates (2,0) on cap 0's support {0}


def test_negatives_accepted_counts_training_negatives() -> None:
    teams = np.vstack([TINY_TEAMS, [[1, 1]]])
    valid = np.append(TINY_VALID, False)
    learner = CapabilityLearner(ONE_CAP, ONE_TASK).fit(teams, np.zeros(4, int), valid)
    assert learner.negatives_accepted_ == 1  # (1,1) gives 1 >= 2/3 although labelled invalid


def test_capability_without_required_task_is_solvable() -> None:
    learner = CapabilityLearner(np.array([[True, True, False]]), np.array([[False, False]]))
    learner.fit(np.array([[1, 0, 0], [0, 0, 1]]), np.array([0, 1]), np.array([True, True]))
    # Objective is alpha_a * min over the support: spread evenly over the two held types.
    np.testing.assert_allclose(learner.capabilities_, [[0.5, 0.5, 0]], atol=1e-7)
    np.testing.assert_allclose(learner.objective_, [0.125], atol=1e-7)
    assert learner.status_ == ["optimal"]


def random_problem(
    rng: np.random.Generator, n_types: int = 4, n_tasks: int = 3, n_caps: int = 3, n_teams: int = 60
) -> tuple[np.ndarray, ...]:
    """A random linear ground truth over random teams: (cap_mask, req_mask, teams, tasks, valid)."""
    cap_mask = rng.random((n_caps, n_types)) < 0.6
    cap_mask[np.arange(n_caps), rng.integers(0, n_types, n_caps)] = True
    req_mask = rng.random((n_caps, n_tasks)) < 0.6
    truth_a = np.where(cap_mask, rng.uniform(0.2, 1.0, cap_mask.shape), 0.0)
    truth_a /= truth_a.sum(axis=1, keepdims=True)
    teams = rng.integers(0, 4, (n_teams, n_types))
    tasks = rng.integers(0, n_tasks, n_teams)
    totals = teams @ truth_a.T
    truth_b = np.where(req_mask, np.quantile(totals, 0.3, axis=0)[:, None], 0.0)
    valid = np.all(totals >= truth_b[:, tasks].T, axis=1)
    for task in range(n_tasks):  # every task needs a positive, else b is unbounded
        rows = np.flatnonzero(tasks == task)
        teams[rows[0]] = 3
        valid[rows[0]] = True
    return cap_mask, req_mask, teams, tasks, valid


@pytest.mark.parametrize("seed", range(4))
def test_reduced_lp_objective_equals_full_lp(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    cap_mask, req_mask, teams, tasks, valid = random_problem(np.random.default_rng(seed))
    reduced = CapabilityLearner(cap_mask, req_mask).fit(teams, tasks, valid)
    monkeypatch.setattr(learn_reduce, "pareto_minimal", lambda points: points)  # every positive
    full = CapabilityLearner(cap_mask, req_mask).fit(teams, tasks, valid)
    assert sum(full.info_["rows"]) > sum(reduced.info_["rows"])
    np.testing.assert_allclose(reduced.objective_, full.objective_, atol=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_backends_agree_on_objective(seed: int) -> None:
    cap_mask, req_mask, teams, tasks, valid = random_problem(
        np.random.default_rng(10 + seed), n_types=5, n_tasks=4, n_caps=4
    )
    highs = CapabilityLearner(cap_mask, req_mask).fit(teams, tasks, valid)
    naive = CapabilityLearner(cap_mask, req_mask, backend="cvxpy").fit(teams, tasks, valid)
    np.testing.assert_allclose(highs.objective_, naive.objective_, atol=1e-6)
    assert highs.status_ == naive.status_ == ["optimal"] * 4


def test_infeasible_capability_gets_named_error() -> None:
    cap_mask = np.array([[True, True], [False, False]])
    req_mask = np.array([[True], [False]])
    with pytest.raises(NoCapableTypeError, match="capability 1 is held by no agent type"):
        CapabilityLearner(cap_mask, req_mask).fit(TINY_TEAMS, TINY_TASKS, TINY_VALID)
    assert issubclass(NoCapableTypeError, InfeasibleError)
    reported = CapabilityLearner(cap_mask, req_mask, on_degenerate="report").fit(
        TINY_TEAMS, TINY_TASKS, TINY_VALID
    )
    assert reported.status_ == ["optimal", "infeasible"]
    assert np.all(reported.capabilities_[1] == 0) and np.isnan(reported.objective_[1])


def test_unbounded_requirement_gets_named_error() -> None:
    # Task 1 requires the capability but none of its teams is valid: b_01 can grow without bound.
    req_mask = np.array([[True, True]])
    tasks = np.array([0, 0, 1])
    valid = np.array([True, True, False])
    with pytest.raises(NoPositiveTeamError, match=r"task\(s\) \[1\]"):
        CapabilityLearner(ONE_CAP, req_mask).fit(TINY_TEAMS, tasks, valid)
    assert issubclass(NoPositiveTeamError, UnboundedError)
    reported = CapabilityLearner(ONE_CAP, req_mask, on_degenerate="report").fit(TINY_TEAMS, tasks, valid)
    assert reported.status_ == ["unbounded"] and np.isinf(reported.requirements_[0, 1])
    assert not reported.predict(np.array([[5, 5]]), np.array([1]))[0]
    np.testing.assert_allclose(reported.requirements_[0, 0], 2 / 3, atol=1e-7)


@pytest.mark.parametrize(
    ("teams", "tasks", "valid", "message"),
    [
        (np.array([[1, 0, 0]]), np.array([0]), np.array([True]), "shape"),
        (np.array([[1, -1]]), np.array([0]), np.array([True]), "negative counts"),
        (np.array([[1, 0]]), np.array([0, 0]), np.array([True]), "tasks must have shape"),
        (np.array([[1, 0]]), np.array([3]), np.array([True]), "out of range"),
        (np.array([[1, 0]]), np.array([0]), np.array([True, False]), "valid must have shape"),
        (np.array([[1, 0]]), np.array([0]), np.array([2]), "boolean"),
    ],
)
def test_bad_samples_get_data_errors(teams, tasks, valid, message: str) -> None:
    with pytest.raises(DataError, match=message):
        CapabilityLearner(ONE_CAP, ONE_TASK).fit(teams, tasks, valid)


def test_bad_masks_and_options() -> None:
    with pytest.raises(DataError, match="capabilities"):
        CapabilityLearner(ONE_CAP, np.ones((2, 1), bool)).fit(TINY_TEAMS, TINY_TASKS, TINY_VALID)
    with pytest.raises(DataError, match="backend"):
        CapabilityLearner(ONE_CAP, ONE_TASK, backend="gurobi").fit(TINY_TEAMS, TINY_TASKS, TINY_VALID)
    with pytest.raises(DataError, match="alpha_b"):
        CapabilityLearner(ONE_CAP, ONE_TASK, alpha_b=0).fit(TINY_TEAMS, TINY_TASKS, TINY_VALID)


def test_predict_before_fit_raises() -> None:
    with pytest.raises(NotFittedError):
        CapabilityLearner(ONE_CAP, ONE_TASK).predict(TINY_TEAMS, TINY_TASKS)


def test_to_model_predicts_like_the_learner() -> None:
    learner = CapabilityLearner(ONE_CAP, ONE_TASK).fit(TINY_TEAMS, TINY_TASKS, TINY_VALID)
    model = learner.to_model(["scout", "hauler"], ["move"], ["explore"])
    again = CapabilityModel.from_json(model.to_json())
    assert again.predict(TINY_TEAMS, ["explore"] * 3).tolist() == [True, True, False]
    assert again.meta["status"] == ["optimal"]


def test_use_negatives_delegates_and_copies(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = {}

    def fake_fit(teams, tasks, valid, capability_mask, requirement_mask, *, alpha_b, alpha_a, **options):
        calls.update(options, alpha_b=alpha_b, alpha_a=alpha_a)
        return types.SimpleNamespace(
            capabilities=np.array([[0.5, 0.5]]),
            requirements=np.array([[0.9]]),
            objective=np.array([1.0]),
            status=["optimal"],
            negatives_accepted=0,
            info={"k": 1},
        )

    monkeypatch.setattr(learn_module, "fit_with_negatives", fake_fit)
    learner = CapabilityLearner(ONE_CAP, ONE_TASK, use_negatives=True, negative_options={"margin": 0.1}).fit(
        TINY_TEAMS, TINY_TASKS, TINY_VALID
    )
    assert calls == {"margin": 0.1, "alpha_b": 1.0, "alpha_a": 0.25, "tol": 1e-7}
    np.testing.assert_allclose(learner.requirements_, [[0.9]])
    assert learner.info_["negatives"] == {"k": 1} and learner.status_ == ["optimal"]
    assert learner.negatives_accepted_ == 0  # recomputed: (0,1) gives 0.5 < 0.9


def brute_minimal(points: np.ndarray) -> np.ndarray:
    """Pareto-minimal distinct rows by definition (quadratic)."""
    unique = np.unique(points, axis=0)
    keep = [p for p in unique if not any(np.all(q <= p) and np.any(q < p) for q in unique)]
    return np.array(keep).reshape(-1, points.shape[1])


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.booleans())
def test_pareto_minimal_matches_definition(seed: int, as_float: bool) -> None:
    rng = np.random.default_rng(seed)
    points = rng.integers(0, 4, (int(rng.integers(1, 30)), int(rng.integers(1, 4))))
    if as_float:
        points = points * 0.7 + 0.1
    expected = brute_minimal(points)
    assert np.array_equal(pareto_minimal(points), expected)
    assert np.array_equal(_minimal_by_sorting(points), expected)
    assert np.array_equal(pareto_minimal(points, grid_limit=0), expected)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000))
def test_fitted_model_accepts_every_training_positive(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n_types, n_tasks, n_caps = (int(v) for v in rng.integers(1, 4, 3))
    cap_mask = rng.random((n_caps, n_types)) < 0.6
    req_mask = rng.random((n_caps, n_tasks)) < 0.6
    teams = rng.integers(0, 5, (int(rng.integers(1, 25)), n_types))
    tasks = rng.integers(0, n_tasks, len(teams))
    valid = rng.random(len(teams)) < 0.5
    learner = CapabilityLearner(cap_mask, req_mask, on_degenerate="report").fit(teams, tasks, valid)
    assert learner.predict(teams[valid], tasks[valid]).all()
    solved = [s == "optimal" for s in learner.status_]
    np.testing.assert_allclose(learner.capabilities_[solved].sum(axis=1), 1.0)
    assert np.all(learner.capabilities_[~cap_mask] == 0)
    assert np.all(learner.requirements_[~req_mask] == 0)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_predict_sparse_matches_model_predict(seed: int) -> None:
    rng = np.random.default_rng(seed)
    matrix_a = np.where(rng.random((4, 3)) < 0.5, rng.random((4, 3)), 0.0)
    matrix_b = np.where(rng.random((4, 5)) < 0.5, rng.random((4, 5)) * 2, 0.0)
    teams = rng.integers(0, 4, (50, 3))
    tasks = rng.integers(0, 5, 50)
    np.testing.assert_array_equal(
        learn_module.predict_sparse(matrix_a, matrix_b, teams, tasks),
        predict_valid(matrix_a, matrix_b, teams, tasks),
    )


def test_joint_solve_falls_back_to_blocks_and_names_the_failing_one() -> None:
    positives = [np.array([[1, 0], [0, 2]])]
    good = learn_reduce.reduced_block(np.array([True, True]), np.array([True]), positives, 1, 1.0, 0.25)
    bad = learn_reduce.reduced_block(np.array([True, True]), np.array([True]), positives, 1, 1.0, 0.25)
    bad.bounds = [(0.0, 0.0)] * 2 + bad.bounds[2:]  # a = 0 contradicts sum a = 1
    (a_good, s_good), (_, s_bad) = learn_reduce.solve_blocks([good, bad], 2)
    assert (s_good, s_bad) == ("optimal", "infeasible")
    np.testing.assert_allclose(a_good, [2 / 3, 1 / 3], atol=1e-7)


def test_solver_failure_is_a_named_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(
        learn_module, "solve_blocks", lambda blocks, n_types: [(np.zeros(n_types), "unbounded")] * len(blocks)
    )
    with pytest.raises(UnboundedError, match="capability 0: the LP solver reports unbounded"):
        CapabilityLearner(ONE_CAP, ONE_TASK).fit(TINY_TEAMS, TINY_TASKS, TINY_VALID)
    reported = CapabilityLearner(ONE_CAP, ONE_TASK, on_degenerate="report").fit(
        TINY_TEAMS, TINY_TASKS, TINY_VALID
    )
    assert reported.status_ == ["unbounded"] and np.isnan(reported.objective_[0])


@pytest.mark.parametrize("mode", ["entire", "random"])
def test_backends_agree_on_a_small_synthetic_case(mode: str) -> None:

    spec = CaseSpec(90, 4, 4, 4, 3, ((3, 2), (4, 2)), 100, 0, 0)
    truth = make_ground_truth(spec, np.random.default_rng(5))
    data = truth.dataset() if mode == "entire" else truth.random_subset(30, np.random.default_rng(6))
    highs = CapabilityLearner(truth.capability_mask, truth.requirement_mask).fit(*data)
    naive = CapabilityLearner(
        truth.capability_mask, truth.requirement_mask, backend="cvxpy", cvxpy_solver="CLARABEL"
    ).fit(*data)
    np.testing.assert_allclose(highs.objective_, naive.objective_, atol=1e-6)
    assert sum(highs.info_["rows"]) < sum(naive.info_["rows"])


def test_pareto_minimal_compresses_sparse_values_before_sorting() -> None:
    points = np.array([[0, 60, 10], [60, 0, 10], [60, 60, 0], [60, 60, 60]] * 3)
    expected = brute_minimal(points)
    assert np.array_equal(pareto_minimal(points, grid_limit=30), expected)
