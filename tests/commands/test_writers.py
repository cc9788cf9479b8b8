"""The commands that write into an experiment folder hold its lock; the ones that run trials stop on Ctrl-C.

A second writer is refused with exit 2 naming the holder's PID, before it writes anything; an
interrupted sweep exits 130, its worker processes gone and its finished trials kept for a rerun.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from capreq.cli import app
from capreq.pipeline import child_processes, process_running
from tests.commands.test_trials import tiny_config
from tests.helpers import REPO, own_session, wait_for_trials

BIN = Path(sys.executable).parent
HOLD = (
    "import sys, time\n"
    "from capreq.pipeline import experiment_lock\n"
    "with experiment_lock(sys.argv[1]):\n"
    "    print('held', flush=True)\n"
    "    time.sleep(120)\n"
)


@pytest.fixture
def held(tmp_path: Path) -> Iterator[tuple[Path, int]]:
    """The tiny experiment, its folder holding an old trials table, locked by another process."""
    config = tiny_config(tmp_path)
    exp_dir = tmp_path / "data" / "tiny"
    exp_dir.mkdir(parents=True)
    (exp_dir / "trials.parquet").write_bytes(b"the trials another run is writing")
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(exp_dir)], cwd=REPO, stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        yield config, holder.pid
    finally:
        holder.kill()
        holder.wait()


def folder(exp_dir: Path) -> dict[str, bytes]:
    """Every file of a folder (but the lock file) and its bytes."""
    return {
        str(p.relative_to(exp_dir)): p.read_bytes()
        for p in sorted(exp_dir.rglob("*"))
        if p.is_file() and p.name != ".capreq.lock"
    }


@pytest.mark.parametrize(
    "command",
    [
        ["import-trials", "{csv}", "{config}", "--force"],
        ["import-trials", "{csv}", "{config}", "--append"],
        ["import-trials", "{csv}", "{config}", "--force", "--learn"],
        ["casestudy", "{config}"],
        ["simulate", "{config}"],
        ["calibrate", "{config}"],
        ["propose", "{config}"],
    ],
    ids=lambda words: "-".join(w for w in words if not w.startswith("{")),
)
def test_a_writer_is_refused_while_another_process_holds_the_experiment(
    held: tuple[Path, int], tmp_path: Path, command: list[str]
) -> None:
    config, pid = held
    csv = tmp_path / "rig.csv"
    csv.write_text("task,team,trial,completion_s\nlook,1-0,0,5.0\n")
    exp_dir = tmp_path / "data" / "tiny"
    before = folder(exp_dir)
    words = [w.format(csv=csv, config=config) for w in command]
    result = CliRunner().invoke(app, words)
    assert result.exit_code == 2, result.output
    assert f"pid {pid}" in result.output and "in use by another capreq run" in result.output
    assert "Traceback" not in result.output
    assert folder(exp_dir) == before  # nothing written, nothing replaced


def test_propose_elsewhere_writes_nothing_into_the_experiment_so_takes_no_lock(
    held: tuple[Path, int], tmp_path: Path
) -> None:
    config, _ = held
    (tmp_path / "data" / "tiny" / "trials.parquet").unlink()  # no trials yet: every team is new
    out = tmp_path / "proposed.csv"
    result = CliRunner().invoke(app, ["propose", str(config), "--n", "2", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert out.read_text().startswith("task,")


@pytest.mark.parametrize(
    ("command", "library"),
    [
        ("simulate", "sample_and_simulate"),
        ("casestudy", "run_case_study"),
        ("calibrate", "calibrate"),
    ],
)
def test_an_interrupted_trial_run_exits_130_and_says_what_is_kept(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, command: str, library: str
) -> None:
    import capreq.experiment

    def stopped(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(capreq.experiment, library, stopped)
    result = CliRunner().invoke(app, [command, str(tiny_config(tmp_path))])
    assert result.exit_code == 130, result.output
    assert "interrupted: 0 finished trials are kept in" in result.output
    assert "run the same command to resume" in result.output
    assert "Traceback" not in result.output


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_ctrl_c_stops_simulate_and_its_workers_and_keeps_the_finished_trials(tmp_path: Path) -> None:
    path = tiny_config(tmp_path)
    raw = yaml.safe_load(path.read_text())
    raw["sim"].update(trials=40, workers=2, region_m=6.0)  # long enough to be stopped mid-sweep
    path.write_text(yaml.safe_dump(raw))
    rows = tmp_path / "data" / "tiny" / "trials.d"
    command = [str(BIN / "capreq"), "simulate", str(path), "--no-logs"]
    with own_session(command, tmp_path, {**os.environ, "COLUMNS": "160"}) as run:
        wait_for_trials(run, rows, 4, timeout_s=60)
        workers = child_processes(run.pid)
        assert len(workers) >= 2
        os.killpg(run.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
        out, err = run.communicate(timeout=30)
    assert run.returncode == 130, out + err
    assert "Traceback" not in out + err
    kept = len(list(rows.rglob("*.json")))
    assert (
        f"interrupted: {kept} finished trials are kept in" in err and "run the same command to resume" in err
    )
    assert kept >= 4 and not (tmp_path / "data" / "tiny" / "trials.parquet").exists()
    assert not [pid for pid in workers if process_running(pid)]
