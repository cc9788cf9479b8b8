"""The bootstrap's pieces on hand-made samples: acceptance at the tolerance and across chunks, the
percentile interval, relabelling at the threshold, resampling with replacement, the tables and
each refusal of bad input."""

from __future__ import annotations

import re
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from capreq.errors import DataError, NotFittedError
from capreq.learn import ModelBootstrap, acceptance, bootstrap_tables
from capreq.learn._bootstrap import CHUNK, _Data, interval

ONE = (np.ones((1, 2), bool), np.ones((1, 1), bool))
COUNT_REFUSAL = "trial counts: need n_trials >= 1 and 0 <= n_success <= n_trials"
LEVELS_REFUSAL = (
    "ModelBootstrap refits cumulative models on fixed patterns: its acceptance is A @ y >= b, "
    "so learner_options cannot set features='levels' or infer_pattern=True"
)
TEAMS = np.array([[1, 0], [2, 0], [0, 1], [0, 2]])
VALID = np.array([False, True, False, True])


def test_acceptance_holds_a_team_exactly_at_b_minus_tol() -> None:
    """Two refits, a = (1, 0); b = 2 and b = 3: a team of 2 meets the first only, of 3 - tol both."""
    a = np.array([[[1.0, 0.0]], [[1.0, 0.0]]])
    b = np.array([[[2.0]], [[3.0]]])
    teams = np.array([[2, 0], [3, 0], [1, 9], [2.75, 0]])
    got = acceptance(a, b, teams, np.zeros(4, int), 0.25)
    assert got.tolist() == [0.5, 1.0, 0.0, 1.0]


def test_acceptance_needs_every_capability_and_reads_each_teams_task() -> None:
    """Two capabilities, two tasks: task 1 needs only the second capability."""
    a = np.array([[[1.0, 0.0], [0.0, 1.0]]])
    b = np.array([[[1.0, 0.0], [1.0, 1.0]]])
    teams = np.array([[1, 1], [0, 1], [1, 0], [0, 1]])
    assert acceptance(a, b, teams, np.array([0, 0, 0, 1]), 0.0).tolist() == [1.0, 0.0, 0.0, 1.0]
    # a column of float task indices, and one team as a flat row, read the same
    assert acceptance(a, b, teams, np.array([[0.0], [0.0], [0.0], [1.0]]), 0.0).tolist() == [1, 0, 0, 1]
    assert acceptance(a, b, np.array([1, 1]), np.array([0]), 0.0).tolist() == [1.0]


def test_acceptance_is_the_same_across_chunk_boundaries() -> None:
    """Over two chunks of teams: every team, the first and last of each chunk too, is judged."""
    rng = np.random.default_rng(5)
    a = rng.dirichlet(np.ones(3), size=(4, 2))  # (S=4, C=2, K=3)
    b = rng.uniform(0, 2, size=(4, 2, 2))
    n = 2 * CHUNK + 5
    teams = rng.integers(0, 4, size=(n, 3))
    tasks = rng.integers(0, 2, size=n)
    have = np.einsum("sck,nk->snc", a, teams)
    need = np.transpose(b[:, :, tasks], (0, 2, 1))
    expected = np.all(have >= need - 1e-7, axis=2).mean(axis=0)
    np.testing.assert_array_equal(acceptance(a, b, teams, tasks, 1e-7), expected)


def test_interval_takes_the_lower_and_higher_order_statistics() -> None:
    """Ten samples 0..9 at level 0.8: percentiles 10 and 90 fall between samples: 0 and 9 (outer)."""
    samples = np.arange(10.0)[:, None] * np.array([1.0, 2.0])
    low, high = interval(samples, 0.8)
    assert low.tolist() == [0.0, 0.0] and high.tolist() == [9.0, 18.0]
    low, high = interval(np.arange(11.0), 0.5)  # percentiles 25 and 75 at positions 2.5 and 7.5
    assert (float(low), float(high)) == (2.0, 8.0)
    low, high = interval(np.arange(11.0))  # the default level 0.9: positions 0.5 and 9.5
    assert (float(low), float(high)) == (0.0, 10.0)
    low, high = interval(np.arange(104))  # integer samples, percentiles 5 and 95 exactly
    assert (low.dtype, high.dtype) == (np.float64, np.float64)
    low, high = interval(np.arange(104.0), 0.5)  # positions 25.75 and 77.25
    assert (float(low), float(high)) == (25.0, 78.0)
    low, high = interval(np.arange(12.0).reshape(3, 4), 0.5, axis=1)
    assert low.tolist() == [0.0, 4.0, 8.0] and high.tolist() == [3.0, 7.0, 11.0]


def test_tables_name_every_masked_pair_with_its_median_and_interval() -> None:
    """Hand-set refits: b / a per (capability, task, type) on the masks only, pi per team."""
    boot = ModelBootstrap(np.array([[True, False], [True, True]]), np.array([[True, False], [False, True]]))
    boot.capabilities_ = np.array(
        [[[1.0, 0.0], [0.5, 0.5]], [[1.0, 0.0], [0.25, 0.75]], [[1.0, 0.0], [0.5, 0.5]]]
    )
    boot.requirements_ = np.array(
        [[[2.0, 0.0], [0.0, 1.0]], [[4.0, 0.0], [0.0, 1.5]], [[3.0, 0.0], [0.0, 1.0]]]
    )
    boot.tol_ = 1e-9
    teams = np.array([[3, 0], [1, 2]])
    accept, agents = bootstrap_tables(
        boot,
        teams,
        np.array([0, 1]),
        (["x", "y"], ["P", "Q"], ["t0", "t1"]),
        level=0.5,
        labels=np.array([1, 0]),
    )
    assert accept.to_dict("list") == {
        "task": ["t0", "t1"],
        "team_id": ["3-0", "1-2"],
        "pi": [2 / 3, 1.0],
        "valid": [True, False],
    }
    assert agents.to_dict("records") == [
        {"capability": "P", "task": "t0", "agent_type": "x", "median": 3.0, "low": 2.0, "high": 4.0},
        {"capability": "Q", "task": "t1", "agent_type": "x", "median": 2.0, "low": 2.0, "high": 6.0},
        {"capability": "Q", "task": "t1", "agent_type": "y", "median": 2.0, "low": 2.0, "high": 2.0},
    ]
    assert accept["valid"].dtype == bool
    accept, agents = bootstrap_tables(
        boot, teams, np.array([0, 1]), (["x", "y"], ["P", "Q"], ["t0", "t1"]), 0.0
    )
    assert list(accept.columns) == ["task", "team_id", "pi"]
    assert agents["low"].tolist() == agents["median"].tolist() == agents["high"].tolist() == [3.0, 2.0, 2.0]
    boot.requirement_mask = np.zeros((2, 2), bool)  # no pair to report: an empty table, its columns named
    _, agents = bootstrap_tables(boot, teams, np.array([0, 1]), (["x", "y"], ["P", "Q"], ["t0", "t1"]))
    assert agents.empty and list(agents.columns) == [
        "capability",
        "task",
        "agent_type",
        "median",
        "low",
        "high",
    ]


def test_relabelling_keeps_a_team_whose_successes_equal_the_requirement() -> None:
    """5 of 5 with 5 required: every resample has 5 successes, so the team stays valid; 0 of 5
    stays invalid; the given labels are ignored once trial counts are there."""
    data = _Data.build(TEAMS, np.zeros(4, int), ~VALID, [5] * 4, [0, 5, 0, 5], [5, 5, 1, 5])
    for seed in range(5):
        teams, _, valid = data.replicate(np.random.default_rng(seed))
        assert valid.tolist() == [team in ([2, 0], [0, 2]) for team in teams.tolist()]


def test_a_replicate_draws_teams_with_replacement_within_each_task() -> None:
    """Over 20 draws some replicate repeats a team (4 teams of one task: 24 of 256 draws are
    permutations), every replicate keeps each task's team count, and the labels follow the rows."""
    tasks = np.array([0, 0, 1, 1, 1])
    teams = np.array([[1, 0], [2, 0], [0, 1], [0, 2], [0, 3]])
    valid = np.array([True, False, True, False, True])
    data = _Data.build(teams, tasks, valid, None, None, None)
    repeated = False
    for seed in range(20):
        got_teams, got_tasks, got_valid = data.replicate(np.random.default_rng(seed))
        assert np.bincount(got_tasks).tolist() == [2, 3]
        for team, task, label in zip(got_teams.tolist(), got_tasks.tolist(), got_valid.tolist(), strict=True):
            row = teams.tolist().index(team)
            assert tasks[row] == task and valid[row] == label
        repeated |= len({tuple(t) for t in got_teams.tolist()}) < 5
    assert repeated


def test_build_refuses_each_bad_shape_and_count() -> None:
    base = (TEAMS, np.zeros(4, int), VALID)
    with pytest.raises(DataError, match=r"must agree: got \(4, 2\), \(3,\), \(4,\)"):
        _Data.build(TEAMS, np.zeros(3, int), VALID, None, None, None)
    with pytest.raises(DataError, match="must agree"):
        _Data.build(TEAMS, np.zeros(4, int), VALID[:3], None, None, None)
    with pytest.raises(DataError, match="must agree"):
        _Data.build(np.zeros(4, int), np.zeros(4, int), VALID, None, None, None)
    for some in ([None, [1] * 4, [1] * 4], [[1] * 4, None, [1] * 4], [[1] * 4, [1] * 4, None]):
        with pytest.raises(DataError, match=r"^n_trials, n_success and required: give all three or none$"):
            _Data.build(*base, *some)
    with pytest.raises(DataError, match="trial counts have 3 rows, teams has 4"):
        _Data.build(*base, [5] * 3, [1] * 3, [1] * 3)
    for trials, successes in (([0, 5, 5, 5], [0] * 4), ([5] * 4, [-1, 0, 0, 0]), ([5] * 4, [6, 0, 0, 0])):
        with pytest.raises(DataError, match=f"^{re.escape(COUNT_REFUSAL)}$"):
            _Data.build(*base, trials, successes, [1] * 4)
    ok = _Data.build(*base, [1, 5, 5, 5], [0, 5, 0, 1], [1] * 4)  # the edges are allowed
    assert ok.counts is not None and ok.counts.tolist() == [[1, 0, 1], [5, 5, 1], [5, 0, 1], [5, 1, 1]]
    assert _Data.build(*base, None, None, None).counts is None
    # floats, 0/1 and columns are read as (n,) int64 tasks and counts and bool labels
    column = _Data.build(
        TEAMS.astype(float),
        np.zeros((4, 1)),
        np.array([[1], [0], [0], [1]]),
        np.full((4, 1), 5.0),
        np.ones((4, 1)),
        np.full((4, 1), 2.0),
    )
    assert column.teams.dtype == np.int64 and column.tasks.dtype == np.int64 and column.valid.dtype == bool
    assert column.tasks.shape == (4,) and column.valid.tolist() == [True, False, False, True]
    assert column.counts is not None and column.counts.dtype == np.int64 and column.counts.shape == (4, 3)


def test_fit_refuses_bad_n_boot_and_level_or_inferred_options() -> None:
    for n_boot in (0, -3, 2.0, "4"):
        with pytest.raises(DataError, match="n_boot must be a positive integer"):
            bad = ModelBootstrap(*ONE, n_boot=n_boot)  # type: ignore[arg-type]
            bad.fit(TEAMS, np.zeros(4, int), VALID)
    for options in ({"features": "levels"}, {"infer_pattern": True}):
        with pytest.raises(DataError, match=f"^{re.escape(LEVELS_REFUSAL)}$"):
            ModelBootstrap(*ONE, n_boot=2, learner_options=options).fit(TEAMS, np.zeros(4, int), VALID)
    one = np.int64(1)  # a numpy integer is a positive integer too
    boot = ModelBootstrap(*ONE, n_boot=one, learner_options={"features": "counts"}, random_state=0)  # type: ignore[arg-type]
    assert boot.fit(TEAMS, np.zeros(4, int), VALID).capabilities_.shape == (1, 1, 2)
    with pytest.raises(NotFittedError, match=r"^ModelBootstrap: call fit before agents_alone$"):
        ModelBootstrap(*ONE).agents_alone()
    with pytest.raises(NotFittedError, match=r"^ModelBootstrap: call fit before acceptance$"):
        ModelBootstrap(*ONE).acceptance(TEAMS, np.zeros(4, int))


def test_fit_reports_degenerate_replicates_even_when_asked_to_raise_and_keeps_the_tol() -> None:
    """on_degenerate is always "report"; the learner's tol is the acceptance slack; a task no
    capability requires is never degenerate; fit_seconds_ lies within the call."""
    masks = (np.ones((1, 2), bool), np.array([[True, False]]))
    tasks = np.array([0, 0, 0, 0, 1])
    teams = np.vstack([TEAMS, [[1, 1]]])
    valid = np.array([False, True, False, False, False])
    boot = ModelBootstrap(
        *masks, n_boot=30, learner_options={"on_degenerate": "raise", "tol": 0.125}, random_state=1
    )
    before = time.perf_counter()
    boot.fit(teams, tasks, valid)
    elapsed = time.perf_counter() - before
    assert boot.tol_ == 0.125 and 0.0 <= boot.fit_seconds_ <= elapsed
    assert boot.degenerate_.shape == (30, 2) and not boot.degenerate_[:, 1].any()
    lost = boot.degenerate_[:, 0]
    assert 0 < lost.sum() < 30  # (2, 0) is the only valid team of 4: lost in (3/4)^4 of the draws
    assert (
        np.isinf(boot.requirements_[lost, 0, 0]).all() and np.isfinite(boot.requirements_[~lost, 0, 0]).all()
    )
    assert ModelBootstrap(*ONE, n_boot=3, random_state=0).fit(TEAMS, np.zeros(4, int), VALID).tol_ == 1e-7


def test_a_generator_seed_and_the_same_integer_seed_give_the_same_refits() -> None:
    by_int = ModelBootstrap(*ONE, n_boot=6, random_state=11).fit(TEAMS, np.zeros(4, int), VALID)
    by_rng = ModelBootstrap(*ONE, n_boot=6, random_state=np.random.default_rng(11))
    by_rng.fit(TEAMS, np.zeros(4, int), VALID)
    np.testing.assert_array_equal(by_int.requirements_, by_rng.requirements_)
    assert by_int.requirements_.shape == (6, 1, 1)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), k=st.integers(0, 2))
def test_acceptance_never_drops_when_a_team_gains_an_agent(seed: int, k: int) -> None:
    """A >= 0, so adding an agent of any type keeps every refit's A y >= b: pi is monotone."""
    rng = np.random.default_rng(seed)
    a = rng.dirichlet(np.ones(3), size=(5, 2))
    b = rng.uniform(0, 3, size=(5, 2, 2))
    teams = rng.integers(0, 4, size=(6, 3))
    tasks = rng.integers(0, 2, size=6)
    bigger = teams + np.eye(3, dtype=int)[k]
    assert np.all(acceptance(a, b, bigger, tasks, 1e-9) >= acceptance(a, b, teams, tasks, 1e-9))


def test_defaults_two_hundred_refits_in_this_process_and_the_callers_executor_is_used() -> None:
    """n_boot defaults to 200 refits in this process; a given executor runs every batch (4 per worker)."""
    boot = ModelBootstrap(*ONE)
    assert (boot.n_boot, boot.workers, boot.executor, boot.learner_options) == (200, 1, None, None)

    class Counting(ThreadPoolExecutor):
        batches = 0

        def map(self, fn, *iterables, **kwargs):
            jobs = list(iterables[0])
            Counting.batches += len(jobs)
            return super().map(fn, jobs, **kwargs)

    with Counting(1) as pool:
        pooled = ModelBootstrap(*ONE, n_boot=10, workers=2, executor=pool, random_state=0)
        pooled.fit(TEAMS, np.zeros(4, int), VALID)
    assert Counting.batches == 8 and pooled.capabilities_.shape == (10, 1, 2)


def test_masks_are_read_as_bool() -> None:
    """Non-zero entries of integer masks allow (the learner alone accepts only 0/1)."""
    boot = ModelBootstrap(np.array([[2, 1]]), np.array([[3]]), n_boot=4, random_state=0)
    plain = ModelBootstrap(*ONE, n_boot=4, random_state=0)
    np.testing.assert_array_equal(
        boot.fit(TEAMS, np.zeros(4, int), VALID).requirements_,
        plain.fit(TEAMS, np.zeros(4, int), VALID).requirements_,
    )


def test_workers_without_an_executor_refit_in_a_process_pool_to_the_same_arrays() -> None:
    serial = ModelBootstrap(*ONE, n_boot=6, random_state=3).fit(TEAMS, np.zeros(4, int), VALID)
    pooled = ModelBootstrap(*ONE, n_boot=6, workers=2, random_state=3).fit(TEAMS, np.zeros(4, int), VALID)
    np.testing.assert_array_equal(serial.requirements_, pooled.requirements_)
    np.testing.assert_array_equal(serial.capabilities_, pooled.capabilities_)
