"""`capreq allocate` names a bad solver or formulation in one line and exits 2, before any solve."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from capreq.cli import app
from tests.helpers import CASE_STUDY


@pytest.mark.parametrize(
    ("option", "value"), [("--solver", "gurobi"), ("--formulation", "bogus")], ids=["solver", "formulation"]
)
def test_a_bad_choice_is_named_with_exit_status_2(option: str, value: str) -> None:
    result = CliRunner().invoke(app, ["allocate", str(CASE_STUDY), "--paper-tables", option, value])
    assert result.exit_code == 2
    assert f"unknown {option.strip('-')} {value!r}" in result.output
    assert "Traceback" not in result.output
