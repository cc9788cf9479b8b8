"""ActiveSampler: dominance-implied labels, uncertain labels, ask never repeats, the loop learns the truth."""

from __future__ import annotations

import numpy as np
import pytest

from capreq import ActiveSampler
from capreq.errors import DataError
from capreq.experiment import CaseSpec, make_ground_truth
from capreq.learn._active import IMPLIED, TENTATIVE, TOLD
from capreq.space import TeamSpace

SPACE = TeamSpace((3, 2, 3), max_team_size=6)


def monotone_truth(teams: np.ndarray) -> np.ndarray:
    """A monotone rule on SPACE: enough weighted agents."""
    return teams @ np.array([1.0, 2.0, 0.5]) >= 3.0


def sampler_for(spaces: list[TeamSpace], n_caps: int = 1) -> ActiveSampler:
    """A sampler where every type may hold every capability and every task may need it."""
    k = spaces[0].n_types
    return ActiveSampler(spaces, np.ones((n_caps, k), bool), np.ones((n_caps, len(spaces)), bool), seed=1)


def test_implied_labels_cover_dominance_and_agree_with_the_truth() -> None:
    rng = np.random.default_rng(0)
    teams = SPACE.enumerate()
    for _ in range(5):
        told = rng.choice(len(teams), size=6, replace=False)
        sampler = sampler_for([SPACE]).tell(np.zeros(6, int), teams[told], monotone_truth(teams[told]))
        lattice = sampler._tasks[0]
        valid_refs = teams[told][monotone_truth(teams[told])]
        invalid_refs = teams[told][~monotone_truth(teams[told])]
        for i, team in enumerate(teams):
            above = any(np.all(team >= v) for v in valid_refs)
            below = any(np.all(team <= z) for z in invalid_refs)
            if i in told:
                assert lattice.state[i] == TOLD
            elif above or below:
                assert lattice.state[i] == IMPLIED and lattice.label[i] == above
            if lattice.state[i] == IMPLIED:  # beyond dominance: the version space (never wrong)
                assert lattice.label[i] == monotone_truth(team[None, :])[0]
        assert sampler.n_implied_ == int(np.sum(lattice.state == IMPLIED))
        assert sampler.n_told_ == 6


def test_ask_never_returns_told_implied_or_repeated_teams() -> None:
    sampler = sampler_for([SPACE, SPACE], n_caps=1)
    seen: set[tuple[int, tuple[int, ...]]] = set()
    while not sampler.done_:
        tasks, teams = sampler.ask(5)
        batch = [(int(t), tuple(y)) for t, y in zip(tasks, teams.tolist(), strict=True)]
        assert len(set(batch)) == len(batch) and not set(batch) & seen
        for t, y in batch:
            lattice = sampler._tasks[t]
            assert lattice.state[lattice.index[y]] == 0
        seen |= set(batch)
        truth = monotone_truth(teams) if len(teams) else np.zeros(0, bool)
        assert sampler.tell(tasks, teams, truth) is sampler
    # every team is labelled, and the labels are the truth
    everything = SPACE.enumerate()
    for task in (0, 1):
        predicted = sampler.predict(everything, np.full(len(everything), task))
        np.testing.assert_array_equal(predicted, monotone_truth(everything))
    assert sampler.n_told_ < 2 * len(everything) / 2  # dominance labelled more than half of them


def test_uncertain_labels_imply_nothing_and_are_asked_again_first() -> None:
    sampler = sampler_for([SPACE])
    team = np.array([[1, 1, 1]])
    sampler.tell([0], team, [True], certain=[False])
    lattice = sampler._tasks[0]
    assert lattice.state[lattice.index[(1, 1, 1)]] == TENTATIVE and sampler.n_implied_ == 0
    _, teams = sampler.ask(3)
    assert teams[0].tolist() == [1, 1, 1] and len(set(map(tuple, teams.tolist()))) == 3
    sampler.tell([0], team, [True])  # more trials settled it
    assert sampler.n_implied_ > 0 and sampler.n_told_ == 1


def test_named_errors() -> None:
    sampler = sampler_for([SPACE])
    with pytest.raises(DataError, match="not in the space of task 0"):
        sampler.tell([0], [[9, 9, 9]], [True])
    sampler.tell([0], [[1, 1, 1]], [True])
    with pytest.raises(DataError, match="contradict monotonicity"):
        sampler.tell([0], [[2, 2, 2]], [False])
    with pytest.raises(DataError, match="one space per task"):
        ActiveSampler([SPACE], np.ones((1, 3), bool), np.ones((1, 2), bool)).ask(1)


def test_ask_tell_on_a_synthetic_oracle_reaches_the_true_model() -> None:
    spec = CaseSpec(99, 3, 4, 3, 3, ((3, 3),), 0.0, 0.0, 0.0)
    truth = make_ground_truth(spec, np.random.default_rng(2))
    sampler = ActiveSampler(truth.spaces, truth.capability_mask, truth.requirement_mask, seed=0)
    teams, tasks, valid = truth.dataset()
    while not sampler.done_:
        asked_tasks, asked = sampler.ask(6)
        sampler.tell(asked_tasks, asked, truth.labels(asked, asked_tasks))
    assert sampler.n_told_ < len(teams) / 2
    np.testing.assert_array_equal(sampler.predict(teams, tasks), valid)
    # the learned A, b alone (not the implied labels) get every team of every space right
    learner = sampler.learner_
    assert learner is not None and learner.negatives_accepted_ == 0
    np.testing.assert_array_equal(learner.predict(teams, tasks), valid)


def test_sampling_curves_measure_both_strategies_on_the_same_truth() -> None:
    from capreq.experiment import sampling_curves

    curves = sampling_curves([0], [0], ["random", "active"], sizes=(5,))
    assert curves[["strategy", "per_task"]].values.tolist() == [["random", 5], ["active", 5]]
    assert curves["error"].between(0, 1).all()
    with pytest.raises(DataError, match="unknown strateg"):
        sampling_curves([0], [0], ["greedy"])


def test_the_disagreement_query_spreads_over_the_more_uncertain_half_of_the_undecided_teams() -> None:
    space = TeamSpace((6, 6))
    teams = space.enumerate()
    told = np.array([[3, 3], [1, 1], [6, 0]])
    picks: dict[str, set[tuple[int, ...]]] = {"range": set(), "disagreement": set()}
    for query in picks:
        for seed in range(12):
            sampler = ActiveSampler(
                [space], np.ones((1, 2), bool), np.ones((1, 1), bool), seed=seed, query=query
            )
            sampler.tell(np.zeros(3, int), told, told.sum(axis=1) >= 6)
            _, team = sampler.ask(1)
            undecided = sampler._tasks[0].undecided()
            score = sampler._scores(0)
            i = sampler._tasks[0].index[tuple(team[0].tolist())]
            assert undecided[i] and score[i] >= np.median(score[undecided]) - 1e-12
            picks[query].add(tuple(team[0].tolist()))
    assert len(teams) > 20 and len(picks["disagreement"]) > len(picks["range"])


def test_the_proportional_query_draws_teams_by_their_score() -> None:
    sampler = ActiveSampler([TeamSpace((1, 1))], np.ones((1, 2), bool), np.ones((1, 1), bool), seed=3)
    sampler._lattices()
    score = np.array([0.0, 0.5, 0.25, 0.25])
    counts = np.zeros(4, int)
    for _ in range(400):
        counts[sampler._pick(score, None, np.array([True, True, True, False]))] += 1
    # index 3 is not open and index 0 has no score: never drawn; index 1 is twice as likely as 2
    assert counts[0] == 0 and counts[3] == 0
    assert 230 < counts[1] < 310 and 90 < counts[2] < 170
    only_open = {sampler._pick(np.zeros(4), None, np.array([False, True, False, True])) for _ in range(40)}
    assert only_open == {1, 3}  # no score anywhere: uniform over the open teams
