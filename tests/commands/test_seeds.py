"""A negative seed, in a config or an option, is one named error with exit 2 in every command."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from capreq.cli import app
from tests.helpers import REPO, raw_config


@pytest.mark.parametrize("command", ["execute", "propose", "casestudy", "simulate", "allocate"])
def test_a_negative_config_seed_is_refused_before_anything_runs(tmp_path: Path, command: str) -> None:
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(raw_config(data_dir=str(tmp_path / "data"), seed=-1)))
    run = CliRunner().invoke(app, [command, str(config)])
    assert run.exit_code == 2, run.output
    assert run.output == f"error: {config}: seed: Input should be greater than or equal to 0\n"
    assert not (tmp_path / "data").exists()


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["allocate", str(REPO / "configs" / "rig_template.yaml"), "--seed", "-1"], "--seed"),
        (["evaluate", "--seed-start", "-1"], "--seed-start"),
        (["bench", "learn", "--seed", "-3"], "--seed"),
    ],
)
def test_a_negative_seed_option_is_a_usage_error(args: list[str], option: str) -> None:
    run = CliRunner().invoke(app, args)
    assert run.exit_code == 2, run.output
    assert f"Invalid value for '{option}': Input should be greater than or equal to 0" in run.output
