"""The learner's reduction: Pareto-minimal rows against brute force on every path, and reduced LPs
with the optimum and status of the full ones."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.optimize import linprog

from capreq.learn._reduce import pareto_minimal, reduced_block, solve_blocks
from capreq.status import SolverStatus


def brute_minimal(points: np.ndarray) -> np.ndarray:
    """Distinct rows no other distinct row is <= componentwise, in lexicographic order."""
    rows = {tuple(p) for p in points.tolist()}
    keep = [
        p for p in rows if not any(q != p and all(a <= b for a, b in zip(q, p, strict=True)) for q in rows)
    ]
    return np.array(sorted(keep), dtype=points.dtype).reshape(-1, points.shape[1])


POINTS = {
    "counts": hnp.arrays(
        np.int64, hnp.array_shapes(min_dims=2, max_dims=2, max_side=6), elements=st.integers(0, 4)
    ),
    "wide counts": hnp.arrays(
        np.int32, st.tuples(st.integers(1, 8), st.integers(1, 3)), elements=st.integers(0, 90)
    ),
    "negative": hnp.arrays(
        np.int16, st.tuples(st.integers(1, 8), st.integers(1, 3)), elements=st.integers(-5, 5)
    ),
    "floats": hnp.arrays(
        np.float64,
        st.tuples(st.integers(1, 8), st.integers(1, 3)),
        elements=st.sampled_from([0.0, 0.25, 1.5, 1e3]),
    ),
}


@pytest.mark.parametrize("grid_limit", [1 << 22, 1])
@pytest.mark.parametrize("kind", list(POINTS))
def test_pareto_minimal_matches_brute_force(kind: str, grid_limit: int) -> None:
    """Grid (counts, ranked values) and sorting (grid_limit 1) paths give brute force's rows and dtype."""

    @settings(max_examples=40, deadline=None)
    @given(points=POINTS[kind])
    def check(points: np.ndarray) -> None:
        got = pareto_minimal(points, grid_limit=grid_limit)
        expected = brute_minimal(points)
        assert got.dtype == points.dtype
        np.testing.assert_array_equal(got, expected)

    check()


def test_pareto_minimal_edge_shapes() -> None:
    """No rows: none; no columns: one (empty) row; not 2-D: a ValueError naming the shape."""
    assert pareto_minimal(np.zeros((0, 3), int)).shape == (0, 3)
    assert pareto_minimal(np.zeros((4, 0), int)).shape == (1, 0)
    with pytest.raises(ValueError, match=r"2-D, got shape \(3,\)"):
        pareto_minimal(np.zeros(3))


def full_lp(support, required, positives, n_tasks, alpha_b, alpha_a) -> float:
    """The paper's LP of one capability with every positive row (no reduction), by linprog."""
    cols, tasks = np.flatnonzero(support), np.flatnonzero(required)
    n_a, n_b = len(cols), len(tasks)
    n = n_a + n_b + 1
    cost = np.zeros(n)
    cost[n_a : n_a + n_b], cost[-1] = -alpha_b / n_tasks, -alpha_a
    rows = []
    for j, i in enumerate(tasks):
        for y in positives[i][:, cols]:
            row = np.zeros(n)
            row[:n_a], row[n_a + j] = -y, 1.0
            rows.append(row)
    for k in range(n_a):
        row = np.zeros(n)
        row[k], row[-1] = -1.0, 1.0
        rows.append(row)
    eq = np.zeros((1, n))
    eq[0, :n_a] = 1.0
    bounds = [(0, None)] * (n_a + n_b) + [(None, None)]
    result = linprog(cost, A_ub=np.array(rows), b_ub=np.zeros(len(rows)), A_eq=eq, b_eq=[1.0], bounds=bounds)
    assert result.status == 0
    return float(result.fun)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), alpha_a=st.sampled_from([0.0, 0.25]))
def test_reduced_block_has_the_full_lp_optimum(seed: int, alpha_a: float) -> None:
    """Dropping dominated rows changes nothing: the reduced LP's optimum is the full LP's."""
    rng = np.random.default_rng(seed)
    n_types, n_tasks = 3, 2
    support = rng.random(n_types) < 0.7
    support[rng.integers(n_types)] = True
    required = np.array([True, rng.random() < 0.5])
    positives = [rng.integers(0, 4, size=(6, n_types)) + 1 for _ in range(n_tasks)]
    block = reduced_block(support, required, positives, n_tasks, 1.0, alpha_a)
    assert block.n_rows <= sum(len(positives[i]) for i in np.flatnonzero(required))
    ((a, status),) = solve_blocks([block], n_types)
    assert status is SolverStatus.OPTIMAL
    assert a.sum() == pytest.approx(1.0) and np.all(a[~support] == 0)
    ours = linprog(
        block.cost,
        A_ub=block.a_ub,
        b_ub=np.zeros(block.a_ub.shape[0]),
        A_eq=block.a_eq,
        b_eq=[1.0],
        bounds=block.bounds,
    )
    assert ours.fun == pytest.approx(full_lp(support, required, positives, n_tasks, 1.0, alpha_a), abs=1e-7)


def test_one_row_block_is_bounded_by_its_row() -> None:
    """One type, one task, one positive team of 2: a = 1 and the LP is optimal (b = 2, not unbounded)."""
    block = reduced_block(np.array([True]), np.array([True]), [np.array([[2]])], 1, 1.0, 0.0)
    assert block.n_rows == 1 and block.a_ub.shape == (1, 2) and block.cost.tolist() == [0.0, -1.0]
    assert [(a.tolist(), status) for a, status in solve_blocks([block], 1)] == [([1.0], SolverStatus.OPTIMAL)]


def test_a_bad_block_is_named_and_the_others_still_solve() -> None:
    """A required task without positives leaves its b unbounded: that block says so, its a is 0, the
    other block is solved on its own."""
    good = reduced_block(np.array([True, True]), np.array([True]), [np.array([[1, 2], [2, 1]])], 1, 1.0, 0.25)
    bad = reduced_block(np.array([True, False]), np.array([True]), [np.zeros((0, 2), int)], 1, 1.0, 0.0)
    (a_good, s_good), (a_bad, s_bad) = solve_blocks([good, bad], 2)
    assert s_good is SolverStatus.OPTIMAL and a_good == pytest.approx([0.5, 0.5])
    assert s_bad is SolverStatus.UNBOUNDED and a_bad.tolist() == [0.0, 0.0]
    assert solve_blocks([], 2) == []
