"""Whatever a config file holds, reading it gives the config or one named ConfigError."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from capreq.cli import app
from capreq.config import MAX_TRIAL_STEPS, load_config, parse_config
from capreq.errors import ConfigError
from tests.helpers import raw_config


def write(tmp_path: Path, data: bytes | str, name: str = "cfg.yaml") -> Path:
    """A config file holding `data`."""
    path = tmp_path / name
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    return path


def config_text(**extra: object) -> str:
    """The tiny config as YAML."""
    return yaml.safe_dump(raw_config(**extra), sort_keys=False)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"\x00\x01\xff\xfe\x00binary", r"cfg.yaml: not UTF-8 text \(byte 2: b'\\xff'\); a binary file"),
        (
            "experiment: tiny\n".encode("utf-16"),
            r"cfg.yaml: not UTF-8 text .* such as UTF-16: save it as UTF-8",
        ),
        (b"experiment: tiny\x00\n", "cfg.yaml: holds NUL bytes"),
        (b"experiment: [unclosed\n", r"cfg.yaml: not valid YAML: .*"),
        (b"- a\n- b\n", "cfg.yaml: top level must be a mapping"),
    ],
)
def test_a_file_that_is_no_yaml_text_is_named(tmp_path: Path, data: bytes, message: str) -> None:
    with pytest.raises(ConfigError, match=message) as caught:
        load_config(write(tmp_path, data))
    assert "\n" not in str(caught.value)  # one line, even for PyYAML's caret drawing


def test_a_folder_is_no_config(tmp_path: Path) -> None:
    (tmp_path / "cfg.yaml").mkdir()
    with pytest.raises(ConfigError, match=r"cfg.yaml: is a folder, not a config file"):
        load_config(tmp_path / "cfg.yaml")


def test_a_utf8_byte_order_mark_is_read(tmp_path: Path) -> None:
    assert load_config(write(tmp_path, b"\xef\xbb\xbf" + config_text().encode())).experiment == "tiny"


def test_a_repeated_key_is_refused_naming_the_key_and_both_lines(tmp_path: Path) -> None:
    text = config_text().replace("seed: 3\n", "seed: 3\nseed: 4\n")
    with pytest.raises(ConfigError, match=r"cfg.yaml: line 3: duplicate key 'seed' \(first on line 2\)"):
        load_config(write(tmp_path, text))
    nested = config_text().replace("  trials: 2\n", "  trials: 2\n  trials: 9\n")
    with pytest.raises(ConfigError, match="duplicate key 'trials'"):
        load_config(write(tmp_path, nested))


@pytest.mark.parametrize("name", [".", "..", "...", "a/b", "a\\b", ""])
def test_the_experiment_is_a_plain_folder_name(name: str) -> None:
    with pytest.raises(ConfigError, match=r"src: experiment: "):
        parse_config(raw_config(experiment=name), source="src")


def test_the_cli_refuses_dot_dot_before_writing_anything(tmp_path: Path) -> None:
    (tmp_path / "data").mkdir()
    config = write(tmp_path, config_text(experiment="..", data_dir=str(tmp_path / "data")))
    run = CliRunner().invoke(app, ["simulate", str(config)])
    assert run.exit_code == 2 and "experiment: '..' is not a folder name" in run.output, run.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cfg.yaml", "data"]
    assert not list((tmp_path / "data").iterdir())


@pytest.mark.parametrize(
    ("section", "value"),
    [("labeling", {"min_probability": float("nan")}), ("labeling", {"min_probability": "nan"})],
)
def test_nan_says_it_is_not_a_number(section: str, value: dict) -> None:
    with pytest.raises(ConfigError, match=r"src: labeling.min_probability: not a number \(NaN\)"):
        parse_config(raw_config(**{section: value}), source="src")


def test_nan_in_a_field_without_bounds_is_refused_too() -> None:
    raw = raw_config()
    raw["learning"]["negative_options"] = {"margin": "nan"}
    with pytest.raises(ConfigError, match=r"learning.negative_options.margin: not a number"):
        parse_config(raw, source="src")


def test_a_negative_seed_is_refused_at_load() -> None:
    with pytest.raises(ConfigError, match="src: seed: Input should be greater than or equal to 0"):
        parse_config(raw_config(seed=-1), source="src")


@pytest.mark.parametrize(
    ("sim", "message"),
    [
        ({"dt_s": 1e-7}, r"600 s / 1e-07 s is 6e\+09 steps a trial \(about 333 h of one core\)"),
        ({"time_cap_s": float("inf")}, "a trial without end"),
    ],
)
def test_a_trial_of_too_many_steps_is_refused_naming_the_fields(sim: dict, message: str) -> None:
    raw = raw_config()
    raw["sim"] = {**raw["sim"], "time_cap_s": 600, **sim}
    with pytest.raises(
        ConfigError, match=rf"src: sim.time_cap_s / sim.dt_s: .*{message}.*limit is 1,000,000"
    ):
        parse_config(raw, source="src")
    raw["sim"].update(time_cap_s=600, dt_s=600 / MAX_TRIAL_STEPS)
    assert parse_config(raw).sim.dt_s == 600 / MAX_TRIAL_STEPS  # at the limit: accepted
