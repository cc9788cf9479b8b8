"""A child forked after a HiGHS solve can solve too: capreq resets HiGHS's thread pool in the child."""

from __future__ import annotations

import os
import signal
import time

import highspy
import numpy as np
import pytest

import capreq  # noqa: F401  (registers the at-fork reset)

HANG_S = 60.0  # a hang guard, not a speed check: the child's solve takes well under a second


def _solve_mip() -> float:
    """A small knapsack-like MIP, solved by HiGHS's branch and bound (which uses its task pool)."""
    highs = highspy.Highs()
    highs.setOptionValue("output_flag", False)
    n = 40
    rng = np.random.default_rng(0)
    highs.addVars(n, np.zeros(n), np.ones(n))
    highs.changeColsCost(n, np.arange(n, dtype=np.int32), -rng.random(n))
    for _ in range(8):
        highs.addRow(-np.inf, 10.0, n, np.arange(n, dtype=np.int32), rng.random(n))
    highs.changeColsIntegrality(n, np.arange(n, dtype=np.int32), np.full(n, highspy.HighsVarType.kInteger))
    highs.run()
    return float(highs.getInfo().objective_function_value)


@pytest.mark.skipif(not hasattr(os, "fork"), reason="fork is POSIX only")
def test_a_forked_child_solves_after_its_parent_did() -> None:
    expected = _solve_mip()
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: solve, report the objective, leave without pytest's cleanup
        os.close(read)
        os.write(write, repr(_solve_mip()).encode())
        os._exit(0)
    os.close(write)
    deadline = time.monotonic() + HANG_S
    while time.monotonic() < deadline:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        time.sleep(0.05)
    else:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        pytest.fail("the forked child hung in HiGHS")
    reported = os.read(read, 100).decode()
    os.close(read)
    assert os.waitstatus_to_exitcode(status) == 0
    assert float(reported) == pytest.approx(expected)
