"""Property test: an exported model, read back, predicts the same label for every team of every task.

Random models (entries in sevenths and thirds, which no short decimal writes exactly, and tasks
whose requirement equals some team's capability, so teams sit exactly on the boundary), random
fleets, every export format: the re-imported model labels every team up to 3 agents per type as the
original does, and keeps its names and fleet.
"""

from __future__ import annotations

import itertools
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from capreq.export import FORMATS, PlannerProblem, export_problem, read_export
from capreq.model import CapabilityModel

FAST = settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SUFFIX = {"itags": ".json", "strata": ".npz", "lp": ".lp", "mps": ".mps", "json": ".json"}
FRACTION = st.sampled_from([0.0, 1.0, 2.0, 1 / 3, 2 / 7, 5 / 7, 4 / 3, 0.1, 2.5])


@st.composite
def problems(draw: st.DrawFn) -> PlannerProblem:
    """K 1-3 agent types, C 1-3 capabilities, M 1-3 tasks; b on the boundary of a team or drawn."""
    k, c, m = draw(st.integers(1, 3)), draw(st.integers(1, 3)), draw(st.integers(1, 3))
    cap = np.array([[draw(FRACTION) for _ in range(k)] for _ in range(c)])
    req = np.zeros((c, m))
    for task in range(m):
        if draw(st.booleans()):  # exactly some team's capability: that team is just valid
            team = np.array([draw(st.integers(0, 3)) for _ in range(k)], float)
            req[:, task] = cap @ team
        else:
            req[:, task] = [draw(FRACTION) for _ in range(c)]
    model = CapabilityModel(
        tuple(f"type{i}" for i in range(k)),
        tuple(f"cap{i}" for i in range(c)),
        tuple(f"task{i}" for i in range(m)),
        cap,
        req,
    )
    fleet = draw(st.one_of(st.none(), st.tuples(*[st.integers(0, 5) for _ in range(k)])))
    return PlannerProblem(model, fleet=fleet)


@FAST
@given(problem=problems())
def test_every_format_reads_back_the_same_labels_on_every_team(problem: PlannerProblem) -> None:
    model = problem.model
    teams = np.array(list(itertools.product(range(4), repeat=len(model.agent_types))))
    with tempfile.TemporaryDirectory() as tmp:
        for fmt in [*FORMATS, "mps"]:
            kind = "lp" if fmt == "mps" else fmt
            path = export_problem(problem, Path(tmp) / f"problem{SUFFIX[fmt]}", kind)
            back = read_export(path, kind)
            assert back.model.agent_types == model.agent_types, fmt
            assert back.model.capabilities == model.capabilities and back.model.tasks == model.tasks, fmt
            assert back.fleet == problem.fleet, fmt
            for task in range(len(model.tasks)):
                tasks = np.full(len(teams), task)
                expected = model.predict(teams, tasks)
                assert np.array_equal(back.model.predict(teams, tasks), expected), (fmt, task)
