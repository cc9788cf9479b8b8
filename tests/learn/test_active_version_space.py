"""Labels the version space implies are never wrong: against brute force on small spaces, and the truth.

Brute force: a model consistent with the certain labels assigns every invalid team one required
capability it fails; for each assignment the consistent models form one polytope (an LP). A label is
truly implied when no assignment admits a model giving the team the other label. Every label the
sampler implies beyond dominance must pass that check.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import linprog

from capreq import ActiveSampler
from capreq.experiment import case_data
from capreq.learn._active import IMPLIED, TOLD
from capreq.learn._version_space import VersionSpace
from capreq.space import TeamSpace

TOL = 1e-7  # the truth's tolerance: valid when A y >= b - TOL
# Brute force: an invalid team misses its failed requirement by at least this. Far above the LP
# solver's feasibility tolerance (1e-7), far below any gap between the small spaces' A y values.
DELTA = 1e-4


def _random_truth(rng: np.random.Generator, k: int, n_caps: int, n_tasks: int):
    """A random (A, b) with patterns: capabilities on 1-3 types, tasks needing 1-2 capabilities."""
    cap = np.zeros((n_caps, k), bool)
    for c in range(n_caps):
        cap[c, rng.choice(k, size=rng.integers(1, min(3, k) + 1), replace=False)] = True
    req = np.zeros((n_caps, n_tasks), bool)
    for m in range(n_tasks):
        req[rng.choice(n_caps, size=rng.integers(1, 3), replace=False), m] = True
    a = np.where(cap, rng.uniform(0.2, 1.0, cap.shape), 0.0)
    a /= a.sum(axis=1, keepdims=True)
    b = np.where(req, rng.uniform(0.6, 2.2, req.shape), 0.0)
    return cap, req, a, b


def _truth_labels(a: np.ndarray, b: np.ndarray, teams: np.ndarray, task: int) -> np.ndarray:
    need = b[:, task] > 0
    return np.all(teams @ a[need].T >= b[need, task] - TOL, axis=1)


def _consistent_model_exists(cap, req, labelled) -> bool:
    """Brute force: some assignment of failed capabilities to invalid teams admits a model (an LP)."""
    n_caps, k = cap.shape
    n_tasks = req.shape[1]
    n_a, n_b = n_caps * k, n_caps * n_tasks
    invalid = [(y, m) for y, m, ok in labelled if not ok]
    choices = [np.flatnonzero(req[:, m]).tolist() for _, m in invalid]
    equality = np.zeros((n_caps, n_a + n_b))
    for c in range(n_caps):
        equality[c, c * k : (c + 1) * k] = 1.0
    bounds = [(0, None) if cap[c, j] else (0, 0) for c in range(n_caps) for j in range(k)]
    bounds += [(0, None) if req[c, m] else (0, 0) for c in range(n_caps) for m in range(n_tasks)]
    rows, rhs = [], []
    for y, m, ok in labelled:
        if ok:
            for c in np.flatnonzero(req[:, m]):
                row = np.zeros(n_a + n_b)
                row[c * k : (c + 1) * k] = -y
                row[n_a + c * n_tasks + m] = 1.0
                rows.append(row)
                rhs.append(0.0)
    for assignment in itertools.product(*choices):
        extra, extra_rhs = [], []
        for (y, m), c in zip(invalid, assignment, strict=True):
            row = np.zeros(n_a + n_b)
            row[c * k : (c + 1) * k] = y
            row[n_a + c * n_tasks + m] = -1.0
            extra.append(row)
            extra_rhs.append(-DELTA)
        a_ub = np.array(rows + extra).reshape(-1, n_a + n_b)
        res = linprog(
            np.zeros(n_a + n_b),
            A_ub=a_ub if len(a_ub) else None,
            b_ub=np.array(rhs + extra_rhs) if len(a_ub) else None,
            A_eq=equality,
            b_eq=np.ones(n_caps),
            bounds=bounds,
            method="highs",
        )
        if res.status == 0:
            return True
    return False


@pytest.mark.parametrize("instance", range(6))
def test_implied_labels_beyond_dominance_pass_brute_force(instance: int) -> None:
    rng = np.random.default_rng(instance)
    k, n_caps, n_tasks = 3, 2, 3
    cap, req, a, b = _random_truth(rng, k, n_caps, n_tasks)
    spaces = [TeamSpace((3, 2, 2))] * n_tasks
    sampler = ActiveSampler(spaces, cap, req, seed=instance)
    teams = spaces[0].enumerate()
    tasks_told, teams_told = [], []
    for m in range(n_tasks):
        pick = rng.choice(len(teams), size=7, replace=False)
        tasks_told += [m] * len(pick)
        teams_told.append(teams[pick])
    told_teams = np.concatenate(teams_told)
    told_tasks = np.array(tasks_told)
    labels = np.concatenate([_truth_labels(a, b, t, m) for m, t in enumerate(teams_told)])
    sampler.tell(told_tasks, told_teams, labels)
    labelled = [
        (y.astype(float), int(m), bool(ok)) for y, m, ok in zip(told_teams, told_tasks, labels, strict=True)
    ]
    assert _consistent_model_exists(cap, req, labelled)  # the truth is one
    checked = 0
    for m, lattice in enumerate(sampler._tasks):
        told = lattice.state == TOLD
        for i in np.flatnonzero(lattice.state == IMPLIED):
            team, label = lattice.teams[i], bool(lattice.label[i])
            assert label == _truth_labels(a, b, team[None, :], m)[0]
            valid_below = np.any(np.all(lattice.teams[told & lattice.label] <= team, axis=1))
            invalid_above = np.any(np.all(lattice.teams[told & ~lattice.label] >= team, axis=1))
            if valid_below or invalid_above:
                continue  # dominance: test_active covers it
            assert not _consistent_model_exists(cap, req, [*labelled, (team.astype(float), m, not label)])
            checked += 1
    assert sampler.n_implied_ == sum(int(np.sum(t.state == IMPLIED)) for t in sampler._tasks)


@pytest.mark.parametrize("case", [0, 1])
def test_version_space_implies_more_than_dominance_and_nothing_wrong_on_case_spaces(case: int) -> None:
    truth, _ = case_data(case, 3)
    tasks = list(range(len(truth.spaces)))
    teams = [truth.spaces[m].enumerate() for m in tasks]
    labels = [truth.labels(t, np.full(len(t), m)) for m, t in zip(tasks, teams, strict=True)]
    rng = np.random.default_rng(case)
    told = [np.isin(np.arange(len(t)), rng.choice(len(t), 40, replace=False)) for t in teams]
    space = VersionSpace(teams, truth.capability_mask, truth.requirement_mask[:, tasks])
    space.update(told, labels)
    surely_valid, surely_invalid = space.implied()
    for m in range(len(teams)):
        assert not np.any(surely_valid[m] & ~labels[m]), (case, m)
        assert not np.any(surely_invalid[m] & labels[m]), (case, m)
    implied = sum(int(np.sum(v | i)) for v, i in zip(surely_valid, surely_invalid, strict=True))
    assert implied > 0.3 * sum(len(t) for t in teams)


@pytest.mark.parametrize(
    ("weights", "need", "seed"), [((0.3, 0.7), 1.9, 1), ((0.5, 0.5), 1.5, 2), ((0.5, 0.5), 2.0, 3)]
)
def test_single_capability_task_is_exact(weights: tuple[float, float], need: float, seed: int) -> None:
    """One task, one capability: the relaxation is the version space, so a team left open can flip.

    Equal weights put several teams exactly on the boundary (ties the strictness check decides)."""
    space = TeamSpace((4, 4))
    teams = space.enumerate()
    truth = teams @ np.array(weights) >= need - 1e-9
    sampler = ActiveSampler([space], np.ones((1, 2), bool), np.ones((1, 1), bool), seed=0)
    pick = np.random.default_rng(seed).choice(len(teams), size=6, replace=False)
    sampler.tell(np.zeros(6, int), teams[pick], truth[pick])
    lattice = sampler._tasks[0]
    labelled = [(t.astype(float), 0, bool(ok)) for t, ok in zip(teams[pick], truth[pick], strict=True)]
    cap, req = np.ones((1, 2), bool), np.ones((1, 1), bool)
    for i in np.flatnonzero(lattice.state == 0):  # undecided: both labels must be possible
        team = teams[i].astype(float)
        assert _consistent_model_exists(cap, req, [*labelled, (team, 0, True)])
        assert _consistent_model_exists(cap, req, [*labelled, (team, 0, False)])
