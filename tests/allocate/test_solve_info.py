"""SolveInfo: the report's `info` lists what the solve did, and reads back as it was written."""

from __future__ import annotations

import json
import math

from capreq.allocate import AllocationResult, SolveInfo, solve_allocation
from capreq.status import SolverStatus
from tests.allocate.helpers import line_problem


def test_unset_fields_are_left_out_and_phase_objectives_written_as_null() -> None:
    info = SolveInfo(threads=2, heuristic_seconds=0.1, sweep_bound=math.inf)
    assert info.to_dict() == {
        "threads": 2,
        "heuristic_objective": None,
        "heuristic_seconds": 0.1,
        "sweep_bound": None,
    }
    assert "local_objective" not in info.to_dict()  # the plan search did not run
    assert SolveInfo().to_dict() == {}


def test_from_dict_reads_what_to_dict_wrote() -> None:
    info = SolveInfo(
        preprocess_seconds=0.01,
        local_objective=None,
        local_seconds=0.2,
        root_lp_bound=math.nan,
        milp_state=SolverStatus.FEASIBLE,
        sweep_complete=False,
        team_policy={"policy": "nominal", "teams": []},
    )
    written = json.loads(json.dumps(info.to_dict()))
    back = SolveInfo.from_dict(written)
    assert back.milp_state is SolverStatus.FEASIBLE
    assert back.root_lp_bound is not None and math.isnan(back.root_lp_bound)  # null float: NaN again
    assert back.local_objective is None and back.local_seconds == 0.2
    assert back.to_dict() == info.to_dict()
    assert SolveInfo.from_dict({**written, "unknown_key": 1}).to_dict() == info.to_dict()


def test_a_solve_report_round_trips() -> None:
    problem = line_problem([10.0, 20.0], [1.0, 2.0], [3], [1.0], [1.0])
    result = solve_allocation(problem, time_limit_s=10)
    report = json.loads(json.dumps(result.to_dict()))
    assert {"preprocess_seconds", "heuristic_objective", "floor_bound", "milp_state"} <= report["info"].keys()
    again = AllocationResult.from_dict(report)
    assert isinstance(again.info, SolveInfo)
    assert json.loads(json.dumps(again.to_dict())) == report
