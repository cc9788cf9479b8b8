"""A solved model's flow as routes: the decoding keeps the flow, the teams and the energy."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from capreq.allocate._plans import decompose_flow, schedule
from tests.allocate.helpers import line_problem


def test_decode_round_trip() -> None:
    """Routes -> integer flow -> decomposed routes carry the same flow, teams and energy."""
    problem = line_problem([10.0, 20.0, 30.0], [1.0, 2.0, 1.0], [3], [1.0], [1.0])

    def as_flow(routes: list) -> np.ndarray:
        flow = np.zeros((1, 5, 5))
        for k, path in routes:
            for a, b in itertools.pairwise(path):
                flow[k, a, b] += 1
        return flow

    routes = [(0, [3, 0, 1, 4]), (0, [3, 1, 2, 4])]
    decoded = decompose_flow(problem, as_flow(routes))
    assert len(decoded) == 2 and all(p[0] == 3 and p[-1] == 4 for _, p in decoded)
    assert np.array_equal(as_flow(decoded), as_flow(routes))
    before, after = schedule(problem, routes), schedule(problem, decoded)
    assert np.array_equal(before.teams, after.teams) and after.energy == pytest.approx(before.energy)
    single = [(0, [3, 2, 0, 4])]
    assert decompose_flow(problem, as_flow(single)) == single
