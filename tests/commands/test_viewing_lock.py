"""`capreq view` and `capreq figures` write under the experiment's lock; bad ports are usage errors."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from typer.testing import CliRunner

from capreq.cli import app
from tests.commands.test_viewing import experiment  # noqa: F401 (the fixture)
from tests.commands.test_writers import HOLD
from tests.helpers import REPO

runner = CliRunner()


@pytest.fixture
def locked(experiment: Path) -> Iterator[tuple[Path, int]]:  # noqa: F811 (the fixture above)
    """The tiny experiment's config, its folder locked by another process (its pid)."""
    exp_dir = experiment.parent / "data" / "tiny"
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(exp_dir)], cwd=REPO, stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        yield experiment, holder.pid
    finally:
        holder.kill()
        holder.wait()


@pytest.mark.parametrize("command", [["view", "model"], ["view", "plan"], ["figures"]])
def test_a_view_or_figures_during_a_run_is_refused_naming_the_holder(
    locked: tuple[Path, int], command: list[str]
) -> None:
    config, pid = locked
    exp_dir = config.parent / "data" / "tiny"
    args = (
        [*command, str(exp_dir), "--config", str(config)]
        if command == ["figures"]
        else [*command, "-c", str(config)]
    )
    run = runner.invoke(app, args)
    assert run.exit_code == 2, run.output
    assert f"is in use by another capreq run (pid {pid}" in " ".join(run.output.split())
    assert not (exp_dir / "views").exists() and not (exp_dir / "report").exists()


def test_a_view_written_outside_the_folder_needs_no_lock(locked: tuple[Path, int], tmp_path: Path) -> None:
    config, _ = locked
    run = runner.invoke(app, ["view", "model", "-c", str(config), "--out", str(tmp_path / "elsewhere.rrd")])
    assert run.exit_code == 0, run.output
    assert (tmp_path / "elsewhere.rrd").exists()


@pytest.mark.parametrize("option", ["--web-port", "--grpc-port"])
@pytest.mark.parametrize("port", ["99999", "0", "-1"])
def test_a_port_outside_1_to_65535_is_a_usage_error(experiment: Path, option: str, port: str) -> None:  # noqa: F811
    run = runner.invoke(app, ["view", "model", "-c", str(experiment), "--web", option, port])
    assert run.exit_code == 2, run.output
    text = " ".join(run.output.replace("│", " ").split())
    assert f"Invalid value for '{option}': Input should be" in text and "Traceback" not in text
    assert not (experiment.parent / "data" / "tiny" / "views").exists()  # refused before writing
