"""The paper's case study on the real pipeline (sample -> simulate -> label -> learn), logs off."""

from __future__ import annotations

from pathlib import Path

import pytest

from capreq.config import load_config
from capreq.experiment._casestudy import run_case_study
from capreq.experiment._story import matrix_tables
from tests.helpers import CASE_STUDY

CONFIG = CASE_STUDY


@pytest.mark.slow
def test_case_study_tells_the_papers_story(tmp_path: Path) -> None:
    config = load_config(CONFIG, {"data_dir": str(tmp_path), "sim.log_traces": False})
    study = run_case_study(config, workers=2)
    assert len(study.teams) == 73 and len(study.trials) == 365
    assert study.teams.groupby("task", sort=False).size().to_dict() == {
        "explore": 20,
        "pick_light": 14,
        "pick_mixed": 10,
        "pick_heavy": 4,
        "find_and_pick": 25,
    }
    table = study.label_table.set_index("task")
    assert (table["error"] <= 0.05).all(), table[["n_valid", "n_errors", "error"]]
    assert (table["n_valid"] > 0).all()
    a, _ = matrix_tables(study.model)
    # smallbot 2 and largebot 3 (range 1.5 m) learn more perception than smallbot 1 and largebot 1.
    assert min(a.loc["smallbot_2", "P"], a.loc["largebot_3", "P"]) > max(
        a.loc["smallbot_1", "P"], a.loc["largebot_1", "P"]
    )
    # largebot 2 (the faster light picker) learns more light manipulation than largebot 3.
    assert a.loc["largebot_2", "ML"] > a.loc["largebot_3", "ML"]
    # Only largebot 3 lifts heavy blocks, so it alone holds MH.
    assert a["MH"].to_dict() == {
        "smallbot_1": 0,
        "smallbot_2": 0,
        "largebot_1": 0,
        "largebot_2": 0,
        "largebot_3": 1,
    }
    assert study.story == {"perception": True, "light": True}
    for name in ("teams", "trials", "labels", "capabilities", "requirements", "label_table"):
        assert (tmp_path / config.experiment / f"{name}.parquet").exists()
    assert (tmp_path / config.experiment / "model.json").exists()
