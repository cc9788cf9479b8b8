"""The README's deployment sequence for real: prefect server on loopback, capreq serve, deployment run."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pandas as pd
import pytest
import yaml

from tests.helpers import free_port, raw_config, stop

pytestmark = pytest.mark.integration
BIN = Path(sys.executable).parent


def wait_until(check, timeout_s: float, what: str, proc: subprocess.Popen | None = None) -> None:
    """Poll `check()` until it is true; fail naming `what` (and the process's exit) on timeout."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"{what}: process exited with {proc.returncode}")
        if check():
            return
        time.sleep(0.5)
    pytest.fail(f"timed out waiting for {what}")


def healthy(api_url: str) -> bool:
    """True when the Prefect API answers /health."""
    try:
        with urllib.request.urlopen(f"{api_url}/health", timeout=2) as reply:
            return reply.status == 200
    except OSError:
        return False


def test_served_pipeline_deployment_runs_to_completion(tmp_path: Path) -> None:
    configs = tmp_path / "configs"
    configs.mkdir()
    (configs / "tiny_deploy.yaml").write_text(
        yaml.safe_dump(raw_config(experiment="tiny_deploy", data_dir=str(tmp_path / "data")))
    )
    port = free_port()
    api_url = f"http://127.0.0.1:{port}/api"
    env = {
        **os.environ,
        "PREFECT_HOME": str(tmp_path / "prefect_home"),
        "PREFECT_UI_ENABLED": "false",
        "PREFECT_API_URL": api_url,
        "PREFECT_LOGGING_LEVEL": "WARNING",
    }
    log = (tmp_path / "processes.log").open("wb")
    server = subprocess.Popen(
        [str(BIN / "prefect"), "server", "start", "--host", "127.0.0.1", "--port", str(port)],
        env=env,
        stdout=log,
        stderr=log,
        start_new_session=True,
    )
    serve = None
    try:
        wait_until(lambda: healthy(api_url), 90, "prefect server", server)
        serve = subprocess.Popen(
            [str(BIN / "capreq"), "serve", "--configs", str(configs)],
            env=env,
            stdout=log,
            stderr=log,
            start_new_session=True,
            cwd=tmp_path,
        )
        wait_until(
            lambda: _deployment_exists(api_url, "capreq-pipeline", "tiny-deploy"),
            90,
            "the served deployment",
            serve,
        )
        run = subprocess.run(
            [
                str(BIN / "prefect"),
                "deployment",
                "run",
                "capreq-pipeline/tiny-deploy",
                "--param",
                "only=learn",
                "--watch",
                "--watch-timeout",
                "120",
            ],
            env=env,
            capture_output=True,
            text=True,
            timeout=180,
        )
        assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
        assert "Completed" in run.stdout
    finally:
        if serve is not None:
            stop(serve)  # before the server: serve pauses its deployments on the way out
        stop(server)
        log.close()
    exp = tmp_path / "data" / "tiny_deploy"
    summary = json.loads((exp / "run_summary.json").read_text())
    assert {r["stage"]: r["status"] for r in summary["stages"]}["learn"] == "ran"
    assert summary["only"] == "learn"
    assert len(pd.read_parquet(exp / "capabilities.parquet")) == 4  # 2 capabilities x 2 agent types
    assert not (exp / "recordings").exists()  # --only learn stops after learn


def _deployment_exists(api_url: str, flow_name: str, name: str) -> bool:
    """True when the API knows deployment flow_name/name."""
    request = urllib.request.Request(f"{api_url}/deployments/name/{flow_name}/{name}")
    try:
        with urllib.request.urlopen(request, timeout=2) as reply:
            return reply.status == 200
    except OSError:
        return False
