"""Greedy insertion in a given task order."""

from __future__ import annotations

from capreq.allocate._search import Greedy
from capreq.allocate._teams import preprocess
from tests.allocate.helpers import line_problem


def test_greedy_on_a_line_sends_one_agent_through_both_tasks() -> None:
    """Two tasks at 10 m and 20 m, one agent: it serves them in the given order and comes home."""
    problem = line_problem([10.0, 20.0], [1.0, 1.0], [1], [1.0], [1.0])
    greedy = Greedy(problem, preprocess(problem))
    s, u = problem.start, problem.terminal
    assert greedy.plan([0, 1]) == [(0, [s, 0, 1, u])]
    assert greedy.plan([1, 0]) == [(0, [s, 1, 0, u])]


def test_greedy_respects_the_battery() -> None:
    """A battery too small to chain both tasks makes the greedy fail rather than overrun it."""
    problem = line_problem([10.0, -10.0], [1.0, 1.0], [1], [1.0], [1.0], limit=39.0)
    assert Greedy(problem, preprocess(problem)).plan([0, 1]) is None
