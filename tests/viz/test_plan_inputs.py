"""Reading a plan back: capreq.allocate.load_plan (the execute and visualize stages, the viewers)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from capreq.allocate import build_problem, load_plan, solve_allocation
from capreq.artifacts import artifact_path
from capreq.config import example_config
from capreq.errors import DataError
from capreq.io import write_json, write_parquet
from capreq.model import CapabilityModel
from capreq.viz._experiment import plan_inputs

PLACES = {"task_locations": {"look": [15.0, 10.0], "fetch": [15.0, 20.0]}}
MODEL = CapabilityModel(("scout", "lifter"), ("P", "ML"), ("look", "fetch"), np.eye(2), np.eye(2))


def test_a_plan_is_read_back_from_the_model_and_the_allocation_report(tmp_path: Path) -> None:
    config = example_config(allocation=PLACES, data_dir=str(tmp_path))
    exp_dir = config.experiment_dir()
    problem, _ = build_problem(config, MODEL)
    result = solve_allocation(problem, time_limit_s=10)
    exp_dir.mkdir(parents=True)
    write_json(result.to_dict(), artifact_path(exp_dir, "allocation_report"))
    # the learned model as its two tables (a folder without model.json reads those)
    write_parquet(MODEL.capability_table(), artifact_path(exp_dir, "capabilities"))
    write_parquet(MODEL.requirement_table(), artifact_path(exp_dir, "requirements"))
    scenario, again, read = load_plan(config)
    assert scenario.node_names == ("look", "fetch", "s", "u")
    assert np.array_equal(again.travel_time, problem.travel_time) and np.array_equal(read.teams, result.teams)
    assert read.objective == pytest.approx(result.objective) and read.routes == result.routes
    *_, execution = plan_inputs(config, exp_dir)
    assert execution is None  # no execute stage yet


def test_no_section_or_no_report_is_named(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="config demo: no `allocation` section, so there is no plan"):
        load_plan(example_config(data_dir=str(tmp_path)))
    with pytest.raises(DataError, match=r"allocation_report\.json: not found; run the allocate stage first"):
        load_plan(example_config(allocation=PLACES), tmp_path)
