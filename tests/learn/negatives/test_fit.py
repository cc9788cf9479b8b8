"""Learning from invalid teams too: known answers, hard positives, noise, determinism, errors."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from capreq.errors import DataError, InfeasibleError, UnboundedError
from capreq.learn import CapabilityLearner
from capreq.learn.negatives._fit import NegativeFit, fit_with_negatives
from capreq.model import predict_valid

PAPER_ONLY = {"max_rounds": 0, "polish": "none", "placement": "tight"}  # the paper's LP, nothing else


def grid(n_types: int, n_max: int) -> np.ndarray:
    """Every team in {0..n_max}^n_types but the empty one."""
    teams = np.array(list(itertools.product(range(n_max + 1), repeat=n_types)))
    return teams[teams.sum(axis=1) > 0]


def truth_dataset(cap: np.ndarray, req: np.ndarray, n_max: int):
    """The entire space of every task, labelled by A^g y >= b^g (the paper's eq. 13)."""
    block = grid(cap.shape[1], n_max)
    teams = np.vstack([block] * req.shape[1])
    tasks = np.repeat(np.arange(req.shape[1]), len(block))
    return teams, tasks, predict_valid(cap, req, teams, tasks)


def random_truth(rng: np.random.Generator, n_tasks: int = 4, n_types: int = 4, n_caps: int = 4):
    """A small ground truth in the spirit of the paper's cases: sparse A, 2 requirements per task."""
    mask = rng.random((n_caps, n_types)) < 0.6
    mask[np.arange(n_caps), rng.integers(n_types, size=n_caps)] = True
    cap = np.where(mask, rng.uniform(0.2, 1.0, mask.shape), 0.0)
    cap /= cap.sum(axis=1, keepdims=True)
    block = grid(n_types, 4)
    req = np.zeros((n_caps, n_tasks))
    for i in range(n_tasks):
        for c in rng.choice(n_caps, size=2, replace=False):
            req[c, i] = np.quantile(block @ cap[c], rng.uniform(0.2, 0.5), method="lower")
    return cap, req


# Two capabilities with the same support, one task needing both: y0 and y1 must each be "enough".
KNOWN_A = np.array([[0.8, 0.2], [0.2, 0.8]])
KNOWN_B = np.array([[1.6], [1.6]])


def test_known_answer_paper_accepts_negatives_ours_rejects_them():
    """Valid = {(2,2),(2,3),(3,2),(3,3)}; the paper's LP learns y0 + y1 >= 4 and so accepts (3,1), (1,3)."""
    teams, tasks, valid = truth_dataset(KNOWN_A, KNOWN_B, 3)
    masks = (np.ones((2, 2), bool), np.ones((2, 1), bool))
    paper = fit_with_negatives(teams, tasks, valid, *masks, **PAPER_ONLY)
    ours = fit_with_negatives(teams, tasks, valid, *masks)
    probe = np.array([[3, 1], [1, 3], [2, 2]])
    assert predict_valid(paper.capabilities, paper.requirements, probe, [0, 0, 0]).tolist() == [
        True,
        True,
        True,
    ]
    assert paper.negatives_accepted == 2
    np.testing.assert_allclose(paper.capabilities, 0.5)
    assert predict_valid(ours.capabilities, ours.requirements, probe, [0, 0, 0]).tolist() == [
        False,
        False,
        True,
    ]
    assert ours.negatives_accepted == 0
    assert np.array_equal(predict_valid(ours.capabilities, ours.requirements, teams, tasks), valid)
    assert ours.info["paper_negatives_accepted"] == 2
    for fit in (paper, ours):  # a flipped slack sign makes every LP unbounded: both would show it
        assert fit.status == ["optimal", "optimal"]
        assert np.all(np.isfinite(fit.objective)) and np.all(np.isfinite(fit.info["penalised_objective"]))
    np.testing.assert_allclose(paper.objective, paper.info["paper_objective"])


def test_paper_baseline_matches_the_learner_objective():
    """With no negatives used, the start point is exactly the paper's LP (same optimum as capreq.learn)."""
    cap, req = random_truth(np.random.default_rng(3))
    teams, tasks, valid = truth_dataset(cap, req, 4)
    paper = fit_with_negatives(teams, tasks, valid, cap > 0, req > 0, **PAPER_ONLY)
    learner = CapabilityLearner(cap > 0, req > 0).fit(teams, tasks, valid)
    np.testing.assert_allclose(paper.objective, learner.objective_, atol=1e-6)
    np.testing.assert_allclose(paper.info["paper_objective"], learner.objective_, atol=1e-6)


def test_entire_space_recovers_the_truths_labels_where_the_paper_errs():
    """Trained on the entire space of a consistent truth, the fit has no training error at all."""
    for seed in range(3):
        cap, req = random_truth(np.random.default_rng(seed))
        teams, tasks, valid = truth_dataset(cap, req, 4)
        fit = fit_with_negatives(teams, tasks, valid, cap > 0, req > 0)
        predicted = predict_valid(fit.capabilities, fit.requirements, teams, tasks)
        assert fit.negatives_accepted == 0
        assert np.array_equal(predicted, valid)
        assert fit.info["paper_negatives_accepted"] >= fit.negatives_accepted


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10_000),
    share=st.floats(0.1, 0.9),
    n_types=st.integers(1, 3),
    n_caps=st.integers(1, 3),
    n_tasks=st.integers(1, 3),
)
def test_every_training_positive_is_accepted_whatever_the_labels(seed, share, n_types, n_caps, n_tasks):
    """Hard positives: arbitrary labels (no truth behind them) still give a model accepting all of them."""
    rng = np.random.default_rng(seed)
    cap_mask = rng.random((n_caps, n_types)) < 0.7
    cap_mask[np.arange(n_caps), rng.integers(n_types, size=n_caps)] = True
    req_mask = rng.random((n_caps, n_tasks)) < 0.7
    teams = rng.integers(0, 4, size=(40, n_types))
    teams[teams.sum(axis=1) == 0, 0] = 1
    tasks = rng.integers(0, n_tasks, size=40)
    valid = rng.random(40) < share
    valid[:n_tasks] = True
    tasks[:n_tasks] = np.arange(n_tasks)  # every task has a positive (else b is unbounded)
    fit = fit_with_negatives(teams, tasks, valid, cap_mask, req_mask)
    predicted = predict_valid(fit.capabilities, fit.requirements, teams, tasks)
    assert predicted[valid].all()
    assert fit.negatives_accepted == int(predicted[~valid].sum())
    np.testing.assert_allclose(fit.capabilities.sum(axis=1), 1.0)
    assert np.all(fit.capabilities[~cap_mask] == 0) and np.all(fit.capabilities >= 0)
    assert np.all(fit.requirements[~req_mask] == 0) and np.all(fit.requirements >= 0)
    assert isinstance(fit, NegativeFit) and fit.status == ["optimal"] * n_caps
    assert np.all(np.isfinite(fit.objective)) and np.all(np.isfinite(fit.info["penalised_objective"]))


def test_two_percent_flipped_labels_give_a_sane_model_and_both_errors():
    """Valid teams that failed by bad luck (2% of all labels flipped valid -> invalid)."""
    rng = np.random.default_rng(11)
    cap, req = random_truth(rng, n_tasks=6, n_types=4, n_caps=5)
    teams, tasks, valid = truth_dataset(cap, req, 4)
    noisy = valid.copy()
    noisy[rng.choice(np.flatnonzero(valid), size=round(0.02 * len(valid)), replace=False)] = False
    errors = {}
    for name, options in (("paper", PAPER_ONLY), ("negatives", {})):
        fit = fit_with_negatives(teams, tasks, noisy, cap > 0, req > 0, **options)
        predicted = predict_valid(fit.capabilities, fit.requirements, teams, tasks)
        assert predicted[noisy].all()  # positives stay hard
        errors[name] = float(np.mean(predicted != valid))  # against the clean truth
        if name == "negatives":
            assert np.all(np.isfinite(fit.requirements)) and fit.requirements.max() <= 4 * 4
            assert fit.info["milp"]["neighbourhoods"] is not None
    print(f"2% flipped labels: error paper {errors['paper']:.3%}, negatives {errors['negatives']:.3%}")
    assert errors["negatives"] < errors["paper"]
    assert errors["negatives"] < 0.03


def test_an_uncuttable_negative_is_given_up_not_forced():
    """(1,1) lies between the positives (2,0) and (0,2): no threshold a.y >= b can exclude it."""
    teams = np.array([[2, 0], [0, 2], [1, 1], [1, 0]])
    valid = np.array([True, True, False, False])
    fit = fit_with_negatives(teams, np.zeros(4, int), valid, np.ones((1, 2), bool), np.ones((1, 1), bool))
    predicted = predict_valid(fit.capabilities, fit.requirements, teams, np.zeros(4, int))
    assert predicted.tolist() == [True, True, True, False]
    assert fit.negatives_accepted == 1
    assert fit.info["negatives_uncuttable"] + fit.info["milp"]["hopeless_negatives"] >= 1


def test_fit_is_deterministic():
    """Same input, same output, bit for bit."""
    cap, req = random_truth(np.random.default_rng(5), n_tasks=5)
    teams, tasks, valid = truth_dataset(cap, req, 4)
    keep = np.random.default_rng(0).random(len(teams)) < 0.2
    first = fit_with_negatives(teams[keep], tasks[keep], valid[keep], cap > 0, req > 0)
    second = fit_with_negatives(teams[keep], tasks[keep], valid[keep], cap > 0, req > 0)
    assert np.array_equal(first.capabilities, second.capabilities)
    assert np.array_equal(first.requirements, second.requirements)
    assert first.negatives_accepted == second.negatives_accepted


def test_diagnostics_are_reported():
    """info says how the fit went."""
    teams, tasks, valid = truth_dataset(KNOWN_A, KNOWN_B, 3)
    fit = fit_with_negatives(teams, tasks, valid, np.ones((2, 2), bool), np.ones((2, 1), bool))
    for key in (
        "rounds",
        "lp_solves",
        "active_negatives",
        "given_up",
        "solve_seconds",
        "seconds",
        "negatives_total",
        "negatives_reduced",
        "positive_rows",
        "milp",
        "history",
    ):
        assert key in fit.info
    assert fit.info["negatives_total"] == int((~valid).sum())
    assert fit.info["negatives_reduced"] <= fit.info["negatives_total"]


def test_named_errors():
    """Bad input gets a named error, not a solver traceback."""
    teams = np.array([[1, 0], [0, 1]])
    tasks, valid = np.array([0, 0]), np.array([True, False])
    with pytest.raises(InfeasibleError, match="capability 1"):
        fit_with_negatives(
            teams, tasks, valid, np.array([[True, True], [False, False]]), np.ones((2, 1), bool)
        )
    with pytest.raises(UnboundedError, match="task 1"):
        fit_with_negatives(teams, tasks, valid, np.ones((1, 2), bool), np.ones((1, 2), bool))
    with pytest.raises(DataError, match="teams must be"):
        fit_with_negatives(teams[:, :1], tasks, valid, np.ones((1, 2), bool), np.ones((1, 1), bool))
    with pytest.raises(DataError, match=">= 0"):
        fit_with_negatives(-teams, tasks, valid, np.ones((1, 2), bool), np.ones((1, 1), bool))
    with pytest.raises(DataError, match="placement"):
        fit_with_negatives(
            teams, tasks, valid, np.ones((1, 2), bool), np.ones((1, 1), bool), placement="middle"
        )
    with pytest.raises(TypeError):
        fit_with_negatives(
            teams, tasks, valid, np.ones((1, 2), bool), np.ones((1, 1), bool), no_such_option=1
        )


def test_capability_learner_end_to_end():
    """CapabilityLearner(use_negatives=True) goes through fit_with_negatives and predicts with it."""
    teams, tasks, valid = truth_dataset(KNOWN_A, KNOWN_B, 3)
    masks = (np.ones((2, 2), bool), np.ones((2, 1), bool))
    paper = CapabilityLearner(*masks).fit(teams, tasks, valid)
    ours = CapabilityLearner(*masks, use_negatives=True, negative_options={"margin": 1e-3}).fit(
        teams, tasks, valid
    )
    assert paper.negatives_accepted_ == 2
    assert ours.negatives_accepted_ == 0
    assert np.array_equal(ours.predict(teams, tasks), valid)
    assert ours.status_ == ["optimal", "optimal"]
