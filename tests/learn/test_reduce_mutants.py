"""The reduction's LP blocks entry by entry, the key-column reduction and the joint solve's split:
known answers written out by hand, so a one-line change to a matrix, a cost or an offset fails."""

from __future__ import annotations

import numpy as np
import pytest

from capreq.learn import _reduce
from capreq.learn._reduce import pareto_minimal, reduced_block, solve_blocks
from capreq.status import SolverStatus

# two tasks over three types; the support is types 0 and 2
SUPPORT = np.array([True, False, True])
POSITIVES = [np.array([[2, 5, 0], [1, 0, 3], [3, 9, 3]]), np.array([[1, 1, 1]])]


def test_block_rows_costs_and_bounds_of_two_tasks_with_the_floor_on_the_whole_support() -> None:
    """Kept rows (1, 3), (2, 0) of task 0 and (1, 1) of task 1; t <= a_k for both support types."""
    block = reduced_block(SUPPORT, np.array([True, True]), POSITIVES, 2, 1.0, 0.5)
    assert block.cols.tolist() == [0, 2] and block.n_rows == 3
    assert block.cost.tolist() == [0.0, 0.0, -0.5, -0.5, -0.5]
    assert block.a_ub.toarray().tolist() == [
        [-1.0, -3.0, 1.0, 0.0, 0.0],
        [-2.0, 0.0, 1.0, 0.0, 0.0],
        [-1.0, -1.0, 0.0, 1.0, 0.0],
        [-1.0, 0.0, 0.0, 0.0, 1.0],
        [0.0, -1.0, 0.0, 0.0, 1.0],
    ]
    assert block.a_eq.toarray().tolist() == [[1.0, 1.0, 0.0, 0.0, 0.0]]
    assert block.bounds == [(0.0, None)] * 4 + [(None, None)]


def test_block_alpha_b_is_shared_over_all_tasks_and_an_unrequired_task_has_no_rows() -> None:
    """alpha_b / n_tasks per b (n_tasks counts every task, not only the required ones); alpha_a 0:
    no t column and no floor rows."""
    block = reduced_block(SUPPORT, np.array([False, True]), POSITIVES, 4, 2.0, 0.0)
    assert block.cost.tolist() == [0.0, 0.0, -0.5]
    assert block.a_ub.toarray().tolist() == [[-1.0, -1.0, 1.0]]
    assert block.bounds == [(0.0, None)] * 3 and block.n_rows == 1


def test_block_floor_column_cost_and_key() -> None:
    """A floor on type 0 only, a cost per type and a key on type 2: rows compared on type 2 alone
    keep the first row with the least type-2 count, (2, 0)."""
    block = reduced_block(
        SUPPORT,
        np.array([True, False]),
        POSITIVES,
        2,
        1.0,
        0.25,
        floor=np.array([True, True, False]),
        column_cost=np.array([0.1, 0.2, 0.3]),
        key=np.array([False, False, True]),
    )
    assert block.cost.tolist() == [0.1, 0.3, -0.5, -0.25]
    assert block.a_ub.toarray().tolist() == [[-2.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 1.0]]
    assert block.n_rows == 1 and block.bounds == [(0.0, None)] * 3 + [(None, None)]


def test_key_keeps_the_first_row_of_each_minimal_key_in_the_points_order() -> None:
    """Two rows share the minimal key (1,): the first of them in the input is kept, whole."""
    positives = [np.array([[0, 2, 0], [4, 1, 7], [3, 1, 2]])]
    block = reduced_block(
        np.ones(3, bool), np.array([True]), positives, 1, 1.0, 0.0, key=np.array([False, True, False])
    )
    assert block.a_ub.toarray().tolist() == [[-4.0, -1.0, -7.0, 1.0]]


def test_a_floor_off_the_support_drops_the_min_term() -> None:
    """No floor column on the support: no t variable even with alpha_a > 0."""
    block = reduced_block(SUPPORT, np.array([True, False]), POSITIVES, 2, 1.0, 0.5, floor=np.array([0, 1, 0]))
    assert block.cost.tolist() == [0.0, 0.0, -0.5] and block.a_ub.shape == (2, 3)
    assert block.bounds == [(0.0, None)] * 3


def test_no_required_task_gives_an_empty_block() -> None:
    block = reduced_block(SUPPORT, np.array([False, False]), POSITIVES, 2, 1.0, 0.0)
    assert block.n_rows == 0 and block.a_ub.shape == (0, 2) and block.cost.tolist() == [0.0, 0.0]
    ((a, status),) = solve_blocks([block], 3)
    assert status is SolverStatus.OPTIMAL and a.sum() == pytest.approx(1.0) and a[1] == 0.0


def test_joint_solve_splits_blocks_of_different_sizes_at_their_offsets() -> None:
    """Blocks of 3, 4 and 3 variables: each gets its own a (by symmetry (0.5, 0.5) in the middle)."""
    one = reduced_block(
        np.array([True, False, False]), np.array([True]), [np.array([[2, 0, 0]])], 1, 1.0, 0.25
    )
    two = reduced_block(
        np.array([False, True, True]), np.array([True]), [np.array([[0, 1, 3], [0, 3, 1]])], 1, 1.0, 0.25
    )
    three = reduced_block(
        np.array([False, False, True]), np.array([True]), [np.array([[0, 0, 5]])], 1, 1.0, 0.25
    )
    got = solve_blocks([one, two, three], 3)
    assert [status for _, status in got] == [SolverStatus.OPTIMAL] * 3
    np.testing.assert_allclose(
        np.array([a for a, _ in got]), np.array([[1, 0, 0], [0, 0.5, 0.5], [0, 0, 1]]), atol=1e-9
    )


def test_pareto_minimal_keeps_the_dtype_and_values_of_uneven_float_levels() -> None:
    """Values far apart (ranked, then mapped back): the rows come back as the input's values."""
    points = np.array([[0.5, 1e6], [2.0, -3.0], [0.5, 2e6], [7.0, -3.0]], dtype=np.float32)
    got = pareto_minimal(points)
    assert got.dtype == np.float32
    assert got.tolist() == [[0.5, 1e6], [2.0, -3.0]]


def _three_blocks() -> list:
    one = reduced_block(np.array([True, False]), np.array([True]), [np.array([[2, 0]])], 1, 1.0, 0.25)
    two = reduced_block(np.array([True, True]), np.array([True]), [np.array([[1, 3], [3, 1]])], 1, 1.0, 0.25)
    three = reduced_block(np.array([False, True]), np.array([True]), [np.array([[0, 4]])], 1, 1.0, 0.0)
    return [one, two, three]


def test_optimal_blocks_take_one_solver_call_and_a_failed_joint_solve_one_per_block(monkeypatch) -> None:
    """The blocks go to HiGHS together; only a joint solve that is not optimal is redone per block."""
    calls = []
    real = _reduce._linprog

    def counted(*args):
        calls.append(len(args[0]))
        return real(*args)

    monkeypatch.setattr(_reduce, "_linprog", counted)
    got = solve_blocks(_three_blocks(), 2)
    assert calls == [3 + 4 + 2] and [s for _, s in got] == [SolverStatus.OPTIMAL] * 3
    bad = reduced_block(np.array([True, False]), np.array([True]), [np.zeros((0, 2), int)], 1, 1.0, 0.0)
    calls.clear()
    got = solve_blocks([*_three_blocks(), bad], 2)
    assert calls == [3 + 4 + 2 + 2, 3, 4, 2, 2]
    assert [s for _, s in got] == [SolverStatus.OPTIMAL] * 3 + [SolverStatus.UNBOUNDED]


def test_a_joint_solve_stopped_at_a_limit_with_a_point_is_redone_per_block(monkeypatch) -> None:
    """A solver that stops at a limit may still return a point: that point is no answer, the blocks
    are solved on their own; a block whose own solve stops so gets a = 0 and the status."""
    real = _reduce._linprog
    n_joint = 3 + 4 + 2

    def limited(cost, *args):
        if len(cost) == n_joint or len(cost) == 4:  # the joint LP and block two stop at a limit
            return np.full(len(cost), 0.5), SolverStatus.ITERATION_LIMIT
        return real(cost, *args)

    monkeypatch.setattr(_reduce, "_linprog", limited)
    got = solve_blocks(_three_blocks(), 2)
    assert [s for _, s in got] == [SolverStatus.OPTIMAL, SolverStatus.ITERATION_LIMIT, SolverStatus.OPTIMAL]
    np.testing.assert_allclose(np.array([a for a, _ in got]), [[1, 0], [0, 0], [0, 1]], atol=1e-9)


def test_pareto_minimal_on_a_grid_too_big_to_allocate_sorts_instead() -> None:
    """Exactly 64 distinct values in each of 11 columns: 64**11 = 2**66 cells, which is 0 in int64; the
    float count sends it to the sorting path, which gives brute force's rows."""
    rng = np.random.default_rng(3)
    points = np.column_stack([np.arange(64) * 100] + [rng.permutation(64) * 100 for _ in range(10)])
    points[:2] = np.sort(points[:2], axis=0)  # row 1 above row 0 in every column: dominated
    expected = [
        p for p in points.tolist() if not any(q != p and all(np.less_equal(q, p)) for q in points.tolist())
    ]
    np.testing.assert_array_equal(pareto_minimal(points), np.array(sorted(expected)))
