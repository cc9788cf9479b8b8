"""HiGHS stops at the wall clock's deadline inside its loops (capreq.allocate._solvers._interrupt_at)."""

from __future__ import annotations

import numpy as np
import pytest

from capreq.allocate._solvers import _interrupt_at

highspy = pytest.importorskip("highspy")


def transport(h: object, rng: np.random.Generator, n: int = 30) -> None:
    """A transportation LP (n x n) the simplex needs many iterations for (presolve off)."""
    cost = rng.uniform(1.0, 10.0, size=n * n)
    h.setOptionValue("output_flag", False)  # type: ignore[attr-defined]
    h.setOptionValue("presolve", "off")  # type: ignore[attr-defined]
    h.addVars(n * n, np.zeros(n * n), np.full(n * n, highspy.kHighsInf))  # type: ignore[attr-defined]
    h.changeColsCost(n * n, np.arange(n * n, dtype=np.int32), cost)  # type: ignore[attr-defined]
    for i in range(n):  # supply rows, then demand rows
        for cols in (np.arange(i * n, (i + 1) * n), np.arange(i, n * n, n)):
            h.addRow(1.0, 1.0, n, cols.astype(np.int32), np.ones(n))  # type: ignore[attr-defined]


def test_a_passed_deadline_interrupts_the_simplex_and_a_later_one_does_not() -> None:
    late = highspy.Highs()
    transport(late, np.random.default_rng(0))
    _interrupt_at(late, -np.inf)  # the deadline has passed before the run starts
    late.run()
    assert late.getModelStatus() == highspy.HighsModelStatus.kInterrupt
    early = highspy.Highs()
    transport(early, np.random.default_rng(0))
    _interrupt_at(early, np.inf)
    early.run()
    assert early.getModelStatus() == highspy.HighsModelStatus.kOptimal
