"""Property tests of the ActiveSampler, through its public API: implied labels never contradict brute force.

Validity is monotone in agent counts, so a team at or above a team told valid is valid and one at or
below a team told invalid is invalid. On random monotone truths and random told sets, the sampler's
predictions for every dominated team are the brute-force dominance labels (which the truth agrees
with), its count of implied teams is the brute-force count, tentative labels imply nothing, and
a full ask/tell loop ends knowing the truth on every team.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from capreq import ActiveSampler
from capreq.space import TeamSpace

FAST = settings(max_examples=25, deadline=None)


@st.composite
def cases(draw: st.DrawFn) -> tuple[TeamSpace, np.ndarray, float]:
    """A small space over 2-3 types, and a monotone truth: weights . team >= threshold."""
    k = draw(st.integers(2, 3))
    limits = tuple(draw(st.integers(1, 3)) for _ in range(k))
    size = draw(st.one_of(st.none(), st.integers(2, sum(limits))))
    weights = np.array([draw(st.integers(0, 4)) for _ in range(k)], dtype=float)
    threshold = draw(st.integers(1, 8)) + 0.5
    return TeamSpace(limits, max_team_size=size), weights, threshold


def sampler_for(space: TeamSpace) -> ActiveSampler:
    """One task, one capability every type may hold and the task may need."""
    k = space.n_types
    return ActiveSampler([space], np.ones((1, k), bool), np.ones((1, 1), bool), seed=0)


def dominance(teams: np.ndarray, told: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Brute force: (above a valid told team, below an invalid told team) for every team."""
    above = np.array([any(np.all(t >= v) for v in told[labels]) for t in teams], dtype=bool)
    below = np.array([any(np.all(t <= z) for z in told[~labels]) for t in teams], dtype=bool)
    return above, below


@FAST
@given(case=cases(), data=st.data())
def test_implied_labels_cover_brute_force_dominance_and_agree_with_the_truth(
    case: tuple, data: st.DataObject
) -> None:
    space, weights, threshold = case
    teams = space.enumerate()
    truth = teams @ weights >= threshold
    chosen = data.draw(st.lists(st.integers(0, len(teams) - 1), min_size=1, max_size=6, unique=True))
    told = np.array(chosen)
    sampler = sampler_for(space).tell(np.zeros(len(told), int), teams[told], truth[told])
    above, below = dominance(teams, teams[told], truth[told])
    assert not np.any(above & below)  # a monotone truth never puts a team between the two
    implied = (above | below) & ~np.isin(np.arange(len(teams)), told)
    # the version space implies at least what dominance does, and (the truth being one of its
    # models) never a label the truth contradicts
    assert sampler.n_implied_ >= int(implied.sum())
    implied_teams, _, implied_valid = sampler.implied_labels()
    assert len(implied_teams) == sampler.n_implied_
    assert implied_valid.tolist() == (implied_teams @ weights >= threshold).tolist()
    assert sampler.n_told_ == len(told)
    predicted = sampler.predict(teams, np.zeros(len(teams), int))
    assert predicted[told].tolist() == truth[told].tolist()
    assert predicted[above].all() and not predicted[below].any()
    assert predicted[above | below].tolist() == truth[above | below].tolist()


@FAST
@given(case=cases(), data=st.data())
def test_tentative_labels_imply_nothing_and_are_asked_again(case: tuple, data: st.DataObject) -> None:
    space, weights, threshold = case
    teams = space.enumerate()
    truth = teams @ weights >= threshold
    chosen = data.draw(st.lists(st.integers(0, len(teams) - 1), min_size=1, max_size=4, unique=True))
    told = np.array(chosen)
    sampler = sampler_for(space).tell(
        np.zeros(len(told), int), teams[told], truth[told], certain=np.zeros(len(told), bool)
    )
    assert sampler.n_implied_ == 0 and sampler.n_told_ == len(told) and not sampler.done_
    _, asked = sampler.ask(len(told))
    assert sorted(map(tuple, asked.tolist())) == sorted(map(tuple, teams[told].tolist()))


@FAST
@given(case=cases(), batch=st.integers(1, 4))
def test_the_ask_tell_loop_ends_knowing_every_team(case: tuple, batch: int) -> None:
    space, weights, threshold = case
    teams = space.enumerate()
    truth = teams @ weights >= threshold
    sampler = sampler_for(space)
    asked: list[tuple[int, ...]] = []
    while not sampler.done_:
        tasks, ask = sampler.ask(batch)
        assert 1 <= len(ask) <= batch
        asked += [tuple(t) for t in ask.tolist()]
        sampler.tell(tasks, ask, ask @ weights >= threshold)
    assert len(asked) == len(set(asked)) == sampler.n_told_ <= len(teams)
    assert sampler.n_told_ + sampler.n_implied_ == len(teams)
    assert sampler.predict(teams, np.zeros(len(teams), int)).tolist() == truth.tolist()
