"""One --set for every command that reads an experiment config, and one error boundary for them all."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
import typer.main
from typer.testing import CliRunner

from capreq.cli import app
from tests.commands.test_trials import tiny_config
from tests.helpers import REPO

CLI = typer.main.get_command(app)
READS_A_CONFIG = [
    "simulate",
    "calibrate",
    "casestudy",
    "import-trials",
    "allocate",
    "execute",
    "propose",
    "labels-oc",
    "figures",
    "doctor",
    "export",
    "view trial",
    "view model",
    "view plan",
    "bench sim",
    "bench uncertainty",
    "runs",
]


@pytest.mark.parametrize("path", READS_A_CONFIG)
def test_every_command_that_reads_a_config_takes_the_shared_set(path: str) -> None:
    command = CLI
    for word in path.split():
        command = command.commands[word]  # type: ignore[attr-defined]
    (option,) = [p for p in command.params if "--set" in p.opts]
    assert option.metavar == "KEY=VALUE" and option.multiple
    assert option.help == "Override a config field: key.path=value (a YAML value; repeatable)."


def test_doctor_looks_in_the_folder_set_moves_it_to_and_refuses_set_with_a_folder(tmp_path: Path) -> None:
    config = tiny_config(tmp_path)
    moved = tmp_path / "scratch" / "tiny"
    moved.mkdir(parents=True)  # empty: the doctor names the folder it looked in
    found = CliRunner().invoke(app, ["doctor", str(config), "--set", f"data_dir={tmp_path / 'scratch'}"])
    assert found.exit_code == 2 and f"{moved}: not an experiment folder" in found.output
    folder = CliRunner().invoke(app, ["doctor", str(moved), "--set", "seed=1"])
    assert folder.exit_code == 2 and "applies to a config" in folder.output


def test_import_trials_applies_set(tmp_path: Path) -> None:
    config = tiny_config(tmp_path)
    csv = tmp_path / "rig.csv"
    csv.write_text("task,team,trial,completion_s\nlook,1-0,0,5.0\n")
    result = CliRunner().invoke(
        app, ["import-trials", str(csv), str(config), "--set", f"data_dir={tmp_path / 'elsewhere'}"]
    )
    assert result.exit_code == 0, result.output
    assert (tmp_path / "elsewhere" / "tiny" / "trials.parquet").exists()
    assert not (tmp_path / "data").exists()


def catches_of_capreq_error(path: Path) -> list[int]:
    """The lines of a module's `except` clauses that name CapreqError."""
    lines = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ExceptHandler) and node.type is not None:
            names = {n.id for n in ast.walk(node.type) if isinstance(n, ast.Name)}
            if "CapreqError" in names:
                lines.append(node.lineno)
    return lines


def test_named_errors_are_caught_only_at_the_boundary_and_where_a_command_has_more_to_do() -> None:
    modules = [*sorted((REPO / "capreq" / "commands").glob("*.py")), REPO / "flows" / "commands.py"]
    catches = {str(p.relative_to(REPO)): n for p in modules if (n := catches_of_capreq_error(p))}
    # the boundary itself, and the doctor, for which an unreadable trials-source record is a finding
    assert set(catches) <= {"capreq/commands/_boundary.py", "capreq/commands/_doctor.py"}, catches
    assert sum(len(n) for n in catches.values()) <= 3
