"""Config checks: a real rig's config without simulator fields, sizes refused at load, early refusals."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from capreq.cli import app
from capreq.config import check_sizes, load_config, parse_config, require_simulator_fields
from capreq.errors import ConfigError
from capreq.sim import run_sweep
from capreq.trials import sample_teams
from tests.helpers import REPO, raw_config

TEMPLATE = REPO / "configs" / "rig_template.yaml"


def test_the_rig_template_loads_without_any_simulator_field() -> None:
    config = load_config(TEMPLATE)
    assert all(a.perception_range_m is None for a in config.agent_types)
    assert all(t.kind is None for t in config.tasks)
    with pytest.raises(ConfigError, match=r"agent_types\[scout\]\.perception_range_m.*tasks\[survey\]\.kind"):
        require_simulator_fields(config)


def test_simulating_a_rig_config_names_the_missing_fields_before_any_trial(tmp_path: Path) -> None:
    config = load_config(TEMPLATE)
    teams = sample_teams(config, np.random.default_rng(0))
    with pytest.raises(
        ConfigError, match=r"simulating trials needs the simulator fields agent_types\[scout\]"
    ):
        run_sweep(config, teams, tmp_path)
    assert not (tmp_path / "trials.d").exists()


def write(tmp_path: Path, raw: dict) -> Path:
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.mark.parametrize(
    ("setting", "field"),
    [("sampling.max_per_type=1000", "sampling.max_per_type"), ("sim.trials=1000000000", "sim.trials")],
)
def test_oversized_work_is_refused_at_load_naming_field_and_limit(
    tmp_path: Path, setting: str, field: str
) -> None:
    command = ["simulate", str(REPO / "configs" / "paper_case_study.yaml"), "--set", setting]
    result = CliRunner().invoke(app, [*command, "--set", f"data_dir={tmp_path}"])
    assert result.exit_code == 2, result.output
    assert f"{field}: " in result.output and "the limit is" in result.output
    assert "MemoryError" not in result.output and result.exception is not None  # typer.Exit, no traceback
    assert not any(tmp_path.iterdir())  # refused before the sample stage wrote anything


def test_sizes_at_the_limit_pass_and_the_memory_is_estimated() -> None:
    config = parse_config(raw_config(sampling={"max_per_type": 50, "max_team_size": 3}))
    check_sizes(config)  # 51^2 candidates: fine
    huge = config.model_copy(update={"sampling": config.sampling.model_copy(update={"max_per_type": 10**6})})
    with pytest.raises(
        ConfigError,
        match=r"1000001\^2 .* candidate teams to enumerate \(about 58.2 TiB\); the limit is 2,000,000",
    ):
        check_sizes(huge)


def test_an_empty_capability_mask_row_is_a_config_error_at_load() -> None:
    raw = raw_config()
    raw["learning"]["capability_mask"]["M"] = []
    with pytest.raises(ConfigError, match=r"capability_mask\[M\]: empty"):
        parse_config(raw)


def test_a_task_nobody_it_allows_can_do_is_refused_before_the_first_trial(tmp_path: Path) -> None:
    raw = raw_config(data_dir=str(tmp_path / "data"))
    raw["agent_types"][1]["manipulation"] = "light"  # the lifter can no longer lift heavy blocks
    raw["tasks"][1].update(kind="pick_heavy")
    result = CliRunner().invoke(app, ["simulate", str(write(tmp_path, raw))])
    assert result.exit_code == 2, result.output
    assert (
        "tasks[pick_light]: no agent type it allows (['lifter']) can lift its heavy blocks" in result.output
    )
    assert not (tmp_path / "data" / "tiny" / "trials.d").exists()
