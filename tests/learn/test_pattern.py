"""Unknown and wrong sparsity patterns: CapabilityLearner(infer_pattern=True), evaluate(patterns=...)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from capreq.errors import DataError
from capreq.experiment import evaluate
from capreq.experiment._pattern_eval import pattern_f1, pattern_masks, projected_f1
from capreq.experiment._synthetic import flip_pattern
from capreq.learn import CapabilityLearner, NoPositiveTeamError, PatternNotLearnableError, predict_sparse
from capreq.learn._pattern import SEARCH_MARGIN, cuts, reduce_samples
from capreq.learn._pattern_prune import consolidate
from capreq.learn._pattern_search import infer_patterns

# Four agent types, three capabilities of two types each, three tasks needing two capabilities each.
TRUE_A = np.array([[0.5, 0.5, 0.0, 0.0], [0.0, 0.0, 0.4, 0.6], [0.3, 0.0, 0.0, 0.7]])
TRUE_B = np.array([[1.4, 0.0, 1.1], [1.5, 1.3, 0.0], [0.0, 1.2, 1.6]])


def _space(max_count: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every team of 0..max_count agents per type for each task, labelled by the truth."""
    teams = np.array([t for t in itertools.product(range(max_count + 1), repeat=4) if any(t)])
    all_teams = np.tile(teams, (3, 1))
    tasks = np.repeat(np.arange(3), len(teams))
    return all_teams, tasks, predict_sparse(TRUE_A, TRUE_B, all_teams, tasks)


def _rows(mask_a: np.ndarray, mask_b: np.ndarray) -> set[tuple[tuple[int, ...], tuple[int, ...]]]:
    """The pattern as a set of rows (support, required tasks), order-free."""
    return {
        (tuple(np.flatnonzero(a)), tuple(np.flatnonzero(b)))
        for a, b in zip(mask_a, mask_b, strict=True)
        if b.any()
    }


@pytest.fixture(scope="module")
def space() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return _space()


def test_unknown_patterns_are_recovered_and_every_label_fits(space):
    teams, tasks, valid = space
    learner = CapabilityLearner(
        np.ones((5, 4), bool), np.ones((5, 3), bool), infer_pattern=True, use_negatives=True
    )
    learner.fit(teams, tasks, valid)
    # five guessed rows, three learned: the number of capabilities comes from the data
    assert learner.capabilities_.shape == (3, 4)
    assert _rows(learner.capabilities_ > 0, learner.requirements_ > 0) == _rows(TRUE_A > 0, TRUE_B > 0)
    assert np.array_equal(learner.predict(teams, tasks), valid)
    assert learner.negatives_accepted_ == 0
    assert learner.info_["pattern"]["hopeless"] == [0, 0, 0]


def test_wrong_entries_are_repaired(space):
    teams, tasks, valid = space
    guess_a = flip_pattern(TRUE_A > 0, 0.25, np.random.default_rng(3), keep_rows_nonempty=True)
    guess_b = flip_pattern(TRUE_B > 0, 0.25, np.random.default_rng(4))
    assert not np.array_equal(guess_a, TRUE_A > 0)
    trusted = CapabilityLearner(guess_a, guess_b, use_negatives=True).fit(teams, tasks, valid)
    assert np.any(trusted.predict(teams, tasks) != valid)  # the wrong pattern, trusted, misleads
    repaired = CapabilityLearner(guess_a, guess_b, infer_pattern=True, use_negatives=True).fit(
        teams, tasks, valid
    )
    assert np.array_equal(repaired.predict(teams, tasks), valid)
    assert _rows(repaired.capabilities_ > 0, repaired.requirements_ > 0) == _rows(TRUE_A > 0, TRUE_B > 0)


def test_paper_refit_keeps_positives_and_the_search_rows_when_they_cut_more():
    teams, tasks, valid = _space(max_count=2)
    learner = CapabilityLearner(np.ones((3, 4), bool), np.ones((3, 3), bool), infer_pattern=True)
    learner.fit(teams, tasks, valid)
    predicted = learner.predict(teams, tasks)
    assert predicted[valid].all()  # a valid team is a hard constraint in every model
    counts = learner.info_["pattern"]["negatives_accepted"]
    assert learner.negatives_accepted_ == min(counts.values())


def test_labels_no_monotone_model_fits_raise_instead_of_a_wrong_model():
    # the assumption: more agents never hurt. Here a larger team fails where a smaller one succeeds.
    teams = np.array([[1, 0], [2, 0], [0, 1], [0, 3]])
    tasks = np.zeros(4, dtype=int)
    valid = np.array([True, False, False, True])
    learner = CapabilityLearner(np.ones((1, 2), bool), np.ones((1, 1), bool), infer_pattern=True)
    with pytest.raises(PatternNotLearnableError, match="task 0: 1"):
        learner.fit(teams, tasks, valid)
    assert issubclass(PatternNotLearnableError, DataError)
    reported = CapabilityLearner(
        np.ones((1, 2), bool), np.ones((1, 1), bool), infer_pattern=True, on_degenerate="report"
    ).fit(teams, tasks, valid)
    assert reported.info_["pattern"]["hopeless"] == [1]
    assert reported.negatives_accepted_ >= 1  # counted, not hidden


def test_without_invalid_teams_nothing_can_be_learned_and_it_says_so(space):
    teams, tasks, valid = space
    learner = CapabilityLearner(np.ones((3, 4), bool), np.ones((3, 3), bool), infer_pattern=True)
    with pytest.raises(PatternNotLearnableError, match="every labelled team is valid"):
        learner.fit(teams[valid], tasks[valid], valid[valid])


def test_a_task_without_valid_teams_is_named_or_predicted_infeasible():
    teams = np.array([[1, 0], [0, 1], [1, 1]])
    tasks = np.array([0, 0, 1])
    valid = np.array([True, False, False])
    masks = (np.ones((1, 2), bool), np.ones((1, 2), bool))
    with pytest.raises(NoPositiveTeamError, match=r"task\(s\) \[1\]"):
        CapabilityLearner(*masks, infer_pattern=True).fit(teams, tasks, valid)
    learner = CapabilityLearner(*masks, infer_pattern=True, on_degenerate="report").fit(teams, tasks, valid)
    assert learner.predict(np.array([[5, 5], [1, 0]]), np.array([1, 0])).tolist() == [False, True]


def test_pattern_scores_match_rows_and_count_only_identifiable_types():
    from capreq.experiment import case_data

    truth, _ = case_data(0, 0, per_task=20)
    assert pattern_f1(truth, truth.A, truth.b) == 1.0
    assert projected_f1(truth, truth.A[::-1], truth.b[::-1]) == 1.0  # row order does not matter
    assert pattern_f1(truth, np.ones_like(truth.A), np.ones_like(truth.b)) < 0.6


def test_evaluation_pattern_modes_hand_the_learner_what_they_say():
    from capreq.experiment import case_data
    from capreq.experiment._evaluate import _pattern_runs

    truth, _ = case_data(0, 0, per_task=8)
    rng = np.random.default_rng(0)
    cap, req, infer = pattern_masks(truth, "unknown", 0.0, rng)
    assert infer and cap.all() and req.all()
    cap, req, infer = pattern_masks(truth, "flipped", 0.1, rng)
    assert infer and (cap != truth.capability_mask).sum() == round(0.1 * cap.size)
    cap, req, infer = pattern_masks(truth, "given", 0.0, rng)
    assert not infer and np.array_equal(cap, truth.capability_mask)
    runs = _pattern_runs(["given", "unknown", "flipped"], [0.0, 0.2], 0.1)
    assert runs == [("given", 0.0), ("given", 0.2), ("unknown", 0.0), ("flipped", 0.1)]
    with pytest.raises(DataError, match="unknown pattern"):
        evaluate(cases=[0], seeds=[0], patterns=["guessed"])


def _two_views() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One capability on types 0, 1, 2; task 0 involves types 0 and 1 only, task 1 types 1 and 2 only."""
    true_a, true_b = np.array([[0.3, 0.3, 0.4]]), np.array([[1.2, 1.5]])
    pairs = [p for p in itertools.product(range(4), repeat=2) if any(p)]
    teams = np.array([(x, y, 0) for x, y in pairs] + [(0, x, y) for x, y in pairs])
    tasks = np.repeat([0, 1], len(pairs))
    return teams, tasks, predict_sparse(true_a, true_b, teams, tasks)


def test_one_capability_seen_by_two_tasks_on_different_types_is_learned_as_one_row():
    teams, tasks, valid = _two_views()
    result = infer_patterns(teams, tasks, valid, np.ones((2, 3), bool), np.ones((2, 2), bool))
    # the search finds one row per task ({0, 1} and {1, 2}); the union row does both jobs
    assert [entry["support"] for entry in result.log] == [[0, 1], [1, 2]]
    assert result.capability_mask.tolist() == [[True, True, True]]
    assert result.requirement_mask.tolist() == [[True, True]]


def test_consolidation_shrinks_a_redundant_pattern_and_keeps_every_cut():
    teams, tasks, valid = _space(2)
    data = reduce_samples(teams, tasks, valid, 3)
    # a redundant pattern: the true rows, each also required by every task, plus a blend of two
    rows = np.vstack([TRUE_A, [0.25, 0.25, 0.25, 0.25]])
    required = np.ones((4, 3), bool)
    before = [c.copy() for c in _cut_by(data, rows, required)]
    small_rows, small_required = consolidate(data, rows, required, SEARCH_MARGIN / 4)
    after = _cut_by(data, small_rows, small_required)
    assert small_required.sum() + (small_rows > 0).sum() < required.sum() + (rows > 0).sum()
    assert all(np.all(a[b]) for a, b in zip(after, before, strict=True))


def _cut_by(data, rows: np.ndarray, required: np.ndarray) -> list[np.ndarray]:
    """Per task, the negatives some row the task requires cuts (thresholds tight at the positives)."""
    out = [np.zeros(len(n), bool) for n in data.negatives]
    for row, req in zip(rows, required, strict=True):
        for task, cut in enumerate(cuts(data, row, SEARCH_MARGIN / 4)):
            out[task] |= cut & req[task]
    return out


def test_n_capabilities_keeps_the_rows_that_cut_most(space):
    teams, tasks, valid = space
    guess = (np.ones((5, 4), bool), np.ones((5, 3), bool))
    full = CapabilityLearner(*guess, infer_pattern=True).fit(teams, tasks, valid)
    two = CapabilityLearner(*guess, infer_pattern=True, n_capabilities=2).fit(teams, tasks, valid)
    assert full.capabilities_.shape[0] == 3 and two.capabilities_.shape[0] == 2
    # the two rows kept are true rows; the dropped one's invalid teams are now accepted
    assert _rows(two.capabilities_ > 0, two.requirements_ > 0) < _rows(TRUE_A > 0, TRUE_B > 0)
    assert two.negatives_accepted_ > full.negatives_accepted_ == 0
    assert two.info_["pattern"]["selection"] == {"requested": 2, "searched": 3, "chosen": 2}


def test_n_capabilities_auto_chooses_the_true_number_by_held_out_error(space):
    teams, tasks, valid = space
    guess = (np.ones((5, 4), bool), np.ones((5, 3), bool))
    learner = CapabilityLearner(
        *guess, infer_pattern=True, n_capabilities="auto", selection_rng=np.random.default_rng(1)
    ).fit(teams, tasks, valid)
    selection = learner.info_["pattern"]["selection"]
    assert selection["chosen"] == 3 == learner.capabilities_.shape[0]
    errors = selection["heldout_error"]
    assert errors[3] < errors[2] < errors[1]  # each true row removed costs held-out teams
    assert selection["n_heldout"] == round(0.25 * len(teams) / 3) * 3


@pytest.mark.parametrize("value", [0, -1, 2.5, "many", True])
def test_n_capabilities_must_be_a_positive_int_or_auto(space, value):
    teams, tasks, valid = space
    learner = CapabilityLearner(
        np.ones((2, 4), bool), np.ones((2, 3), bool), infer_pattern=True, n_capabilities=value
    )
    with pytest.raises(DataError, match="n_capabilities"):
        learner.fit(teams, tasks, valid)


def test_n_capabilities_without_pattern_inference_is_refused(space):
    teams, tasks, valid = space
    learner = CapabilityLearner(TRUE_A > 0, TRUE_B > 0, n_capabilities=2)
    with pytest.raises(DataError, match="infer_pattern"):
        learner.fit(teams, tasks, valid)


def test_config_n_capabilities_reaches_the_stage_and_needs_pattern_inference():
    import pandas as pd

    from capreq.config import example_config, parse_config
    from capreq.errors import ConfigError
    from capreq.learn import learn_from_labels

    raw = example_config().model_dump(mode="json")
    raw["learning"].update(n_capabilities="auto")
    with pytest.raises(ConfigError, match=r"learning\.n_capabilities"):
        parse_config(raw)
    config = example_config()
    labels = pd.DataFrame(
        {
            "task": ["look"] * 4 + ["fetch"] * 3,
            "scout": [1, 0, 2, 0, 0, 0, 1],
            "lifter": [0, 1, 0, 0, 1, 2, 0],
            "valid": [True, True, True, False, False, True, False],
        }
    )
    update = {"infer_pattern": True, "use_negatives": True, "n_capabilities": 1}
    limited = config.model_copy(update={"learning": config.learning.model_copy(update=update)})
    assert limited.section_dump("learning")["learning"]["n_capabilities"] == 1
    model, report = learn_from_labels(labels, limited)
    assert len(model.capabilities) == 1 and report["capability_selection"]["chosen"] == 1
    assert report["n_capabilities"] == 1


def test_an_invalid_team_no_row_can_cut_is_counted_as_uncut_not_hidden():
    """The assumption: a greedy search on rows A y >= b. Two of a kind carry the task, one of each does
    not: (1, 1) dominates no valid team, yet every row gives it the mean of (2, 0) and (0, 2)."""
    teams = np.array([[2, 0], [0, 2], [1, 1]])
    valid = np.array([True, True, False])
    learner = CapabilityLearner(np.ones((2, 2), bool), np.ones((2, 1), bool), infer_pattern=True)
    learner.fit(teams, np.zeros(3, int), valid)
    assert learner.info_["pattern"]["hopeless"] == [0]
    assert learner.info_["pattern"]["uncut"] == 1 == learner.negatives_accepted_
