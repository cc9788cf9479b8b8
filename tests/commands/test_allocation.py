"""`capreq allocate` names a bad choice with exit status 2, prints the pipeline's plan whole, and its
status line says who found the plan and who proved it."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import pandas as pd
import pytest
from typer.testing import CliRunner

from capreq.allocate import paper_model
from capreq.cli import app
from capreq.commands._allocation import named_depot, status_lines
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


def printed_table(output: str, title: str, end: str) -> list[list[str]]:
    """The cells of a rich table the command printed, between its title and the next heading."""
    return [
        [cell.strip() for cell in line.strip("│").split("│")]
        for line in output.split(title)[1].split(end)[0].splitlines()
        if line.startswith("│")
    ]


def cells(frame: pd.DataFrame) -> list[list[str]]:
    """A table's rows as the command prints them (floats to one decimal)."""
    return [
        [f"{v:.1f}" if isinstance(v, float) else str(v) for v in row] for row in frame.itertuples(index=False)
    ]


@pytest.mark.parametrize(
    ("options", "overrides"),
    [
        ([], {}),
        (
            ["--seed", "7", "--formulation", "arc", "--time-limit", "30", "--set", "allocation.fleet=3"],
            {
                "seed": 7,
                "allocation.formulation": "arc",
                "allocation.time_limit_s": 30,
                "allocation.fleet": 3,
            },
        ),
    ],
    ids=["config", "options-and-set"],
)
def test_capreq_allocate_prints_the_allocate_stages_plan(
    tmp_path: Path, options: list[str], overrides: dict[str, object]
) -> None:
    # the command's options and --set are config overrides: the stage run on the overridden config
    # must give the very plan the command prints (teams, every route leg, objective and status)
    path = tie_config(tmp_path)
    config = load_config(path, overrides)
    exp_dir = config.experiment_dir()
    exp_dir.mkdir(parents=True)
    paper_model(config).to_json(exp_dir / "model.json")
    allocate.fn(config, str(exp_dir), {})  # the pipeline's allocate stage, without Prefect
    report = json.loads((exp_dir / "allocation_report.json").read_text())
    result = CliRunner().invoke(app, ["allocate", str(path), *options])
    assert result.exit_code == 0, result.output
    assert len(pd.read_parquet(exp_dir / "plan.parquet")) > 0
    assert printed_table(result.output, "Teams", "Schedule") == cells(
        pd.read_parquet(exp_dir / "plan.parquet")
    )
    # every agent's name whole, however narrow the console; the depot named as such, not s and u
    routes = printed_table(result.output, "Routes", "plan check")
    assert routes == cells(named_depot(pd.read_parquet(exp_dir / "routes.parquet")))
    assert {row[3] for row in routes if row[2] == "0"} == {"depot"}
    assert not {"s", "u"} & {cell for row in routes for cell in row[3:5]}
    assert f"objective {report['objective']:.2f}, bound {report['bound']:.2f}" in result.output
    assert f"the {report['formulation']}/{report['solver']} solve" in result.output


def test_allocate_reads_the_model_and_names_the_team_policy(tmp_path: Path) -> None:
    path = tie_config(tmp_path)
    exp_dir = load_config(path).experiment_dir()
    missing = CliRunner().invoke(app, ["allocate", str(path)])
    assert missing.exit_code == 2
    assert f"{exp_dir / 'model.json'}: no learned model" in missing.output
    both = CliRunner().invoke(app, ["allocate", str(path), "--paper-tables", "--model", "m.json"])
    assert both.exit_code == 2 and "give either --model or --paper-tables, not both" in both.output
    # the evidence policy needs the label stage's labels: the stage's error, named
    evidence = CliRunner().invoke(
        app, ["allocate", str(path), "--paper-tables", "--set", "allocation.teams=evidence"]
    )
    assert evidence.exit_code == 2 and "evidence needs the labels table" in evidence.output
    # a --set the config refuses is refused as in the stage
    bad = CliRunner().invoke(
        app, ["allocate", str(path), "--paper-tables", "--set", "allocation.solver=nope"]
    )
    assert bad.exit_code == 2 and "allocation.solver: Input should be 'cbc' or 'highs'" in bad.output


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
