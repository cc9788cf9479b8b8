"""`capreq allocate` names a bad choice with exit status 2, prints the pipeline's plan whole, and its
status line says who found the plan and who proved it."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pandas as pd
import pytest
from typer.testing import CliRunner

from capreq.allocate import paper_model
from capreq.cli import app
from capreq.commands._allocation import status_lines
from capreq.config import load_config
from tasks.allocate import allocate
from tests.helpers import CASE_STUDY


@pytest.mark.parametrize(
    ("option", "value"), [("--solver", "gurobi"), ("--formulation", "bogus")], ids=["solver", "formulation"]
)
def test_a_bad_choice_is_named_with_exit_status_2(option: str, value: str) -> None:
    result = CliRunner().invoke(app, ["allocate", str(CASE_STUDY), "--paper-tables", option, value])
    assert result.exit_code == 2
    assert f"unknown {option.strip('-')} {value!r}" in result.output
    assert "Traceback" not in result.output


def tie_config(tmp_path: Path) -> Path:
    """The case study with seed 1 (the seed picks another tied plan than seed 0), its data in tmp."""
    text = (
        CASE_STUDY.read_text()
        .replace("seed: 7", "seed: 1")
        .replace("data_dir: data", f"data_dir: {tmp_path}")
    )
    assert "seed: 1" in text
    path = tmp_path / "paper_case_study.yaml"
    path.write_text(text)
    return path


def test_capreq_allocate_prints_the_pipelines_plan(tmp_path: Path) -> None:
    config = load_config(tie_config(tmp_path))
    exp_dir = config.experiment_dir()
    exp_dir.mkdir(parents=True)
    paper_model(config).to_json(exp_dir / "model.json")
    allocate.fn(config, str(exp_dir), {})  # the pipeline's allocate stage, without Prefect
    stage_routes = pd.read_parquet(exp_dir / "routes.parquet")
    result = CliRunner().invoke(app, ["allocate", str(tmp_path / "paper_case_study.yaml")])
    assert result.exit_code == 0, result.output
    printed = [
        [cell.strip() for cell in line.strip("│").split("│")]
        for line in result.output.split("Routes")[1].split("plan check")[0].splitlines()
        if line.startswith("│")
    ]
    expected = [
        [f"{v:.1f}" if isinstance(v, float) else str(v) for v in row]
        for row in stage_routes.itertuples(index=False)
    ]
    assert printed == expected  # every agent's name whole, however narrow the console


def test_the_status_line_says_who_found_the_plan_and_who_proved_it() -> None:
    def result(status: str, source: str) -> SimpleNamespace:
        return SimpleNamespace(
            status=status,
            source=source,
            has_plan=True,
            formulation="strong",
            solver="highs",
            message="",
            objective=10.0,
            bound=9.0,
            gap=0.1,
            makespan=5.0,
            energy=1.0,
            solve_seconds=0.5,
        )

    assert status_lines(result("optimal", "heuristic"))[0] == (
        "status optimal: the heuristic's plan; the strong/highs solve proved it optimal"
    )
    assert (
        status_lines(result("optimal", "milp"))[0]
        == "status optimal: the strong/highs solve's plan, proved optimal"
    )
    assert "did not prove it optimal" in status_lines(result("feasible", "heuristic"))[0]
    assert status_lines(result("feasible", "milp"))[0].endswith("not proved optimal")
    empty = SimpleNamespace(
        status="no_solution", has_plan=False, formulation="arc", solver="cbc", message="why"
    )
    assert status_lines(empty) == ["status no_solution (arc/cbc): no plan", "why"]
