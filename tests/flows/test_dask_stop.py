"""Stopping `capreq run` on the Dask runner: exit 130, no tracebacks, and the summary names simulate."""

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path

import pytest
import yaml

from tests.helpers import own_session, raw_config, user_env, wait_for_trials

BIN = Path(sys.executable).parent


@pytest.mark.integration
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.usefixtures("project_home")  # the run starts the project server in tmp_path: stop it after
def test_a_stopped_dask_run_exits_130_naming_simulate_without_tracebacks(tmp_path: Path, sig: int) -> None:
    raw = raw_config(data_dir="scratch", runner={"kind": "dask", "workers": 2})
    raw["sim"].update(trials=60, region_m=6.0)  # long enough to be stopped mid-sweep
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(raw))
    command = [str(BIN / "capreq"), "run", "tiny.yaml", "--no-progress"]
    with own_session(command, tmp_path, user_env()) as run:
        wait_for_trials(run, tmp_path / "scratch" / "tiny" / "trials.d", 3, timeout_s=600)
        os.killpg(run.pid, sig)
        out, err = run.communicate(timeout=120)
    assert run.returncode == 130, out + err
    assert "Traceback" not in out + err and "resource_tracker" not in err, err
    assert "interrupted during simulate" in " ".join(out.split())
    summary = json.loads((tmp_path / "scratch" / "tiny" / "run_summary.json").read_text())
    assert [(r["stage"], r["status"]) for r in summary["stages"]][-1] == ("simulate", "interrupted")
