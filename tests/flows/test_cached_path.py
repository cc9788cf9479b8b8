"""What a rerun from cache loads: a cached stage imports none of its code, an all-cached run no Prefect."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from capreq.pipeline import resolve_run
from tests.helpers import raw_config

# Run `capreq run ARGS` in this process and write its exit code and the modules it loaded to OUT.
PROBE = """
import json, sys
from flows.app import app
try:
    code = app(sys.argv[2:], standalone_mode=False)
except SystemExit as exc:
    code = exc.code
code = 0 if code is None else code
with open(sys.argv[1], "w") as out:
    json.dump({"code": code, "modules": sorted(sys.modules)}, out)
"""
# Never on the path of `--only learn` when sample, simulate and label come from their cache.
HEAVY = ("capreq.sim", "capreq.viz", "capreq.allocate", "capreq.experiment")
HEAVY += ("rerun", "matplotlib", "cvxpy", "pulp")


def _loaded(tmp_path: Path, *args: str) -> tuple[int, set[str]]:
    """Exit code and sys.modules of `capreq run ARGS` in a fresh process (on the session's harness)."""
    out = tmp_path / "modules.json"
    proc = subprocess.run(
        [sys.executable, "-c", PROBE, str(out), "run", *args, "--no-progress"],
        cwd=tmp_path,
        env={**os.environ, "COLUMNS": "160"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.exists(), proc.stdout[-2000:] + proc.stderr[-2000:]
    found = json.loads(out.read_text())
    return found["code"], set(found["modules"])


@pytest.fixture()
def cached_experiment(
    tmp_path: Path, prefect_harness: None, monkeypatch: pytest.MonkeyPatch
) -> tuple[Path, Path]:
    """A tiny experiment run once in this process; its config, its folder. Runs use the harness."""
    from prefect.settings import PREFECT_API_URL

    from flows.console import run_with_progress

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("PREFECT_API_URL", str(PREFECT_API_URL.value()))  # the harness: no project server
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(raw_config(data_dir="data", experiment="cachedpath")))
    plan = resolve_run(config)
    summary = run_with_progress(plan, show_progress=False)
    assert not summary.error
    return config, plan.experiment_dir


def test_a_learn_rerun_loads_no_simulator_solver_or_drawing_stack(
    cached_experiment: tuple[Path, Path],
) -> None:
    config, exp_dir = cached_experiment
    code, modules = _loaded(config.parent, str(config), "--only", "learn")
    assert code == 0
    rows = json.loads((exp_dir / "run_summary.json").read_text())["stages"]
    statuses = {r["stage"]: r["status"] for r in rows}
    assert statuses["learn"] == "ran" and {statuses[s] for s in ("sample", "simulate", "label")} == {"cached"}
    assert "prefect" in modules and "capreq.learn" in modules  # the flow did run, and learn with it
    assert not [m for m in modules if any(m == h or m.startswith(h + ".") for h in HEAVY)]


def test_a_run_with_nothing_to_run_loads_no_prefect_and_is_still_recorded(
    cached_experiment: tuple[Path, Path],
) -> None:
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import FlowRunFilter, FlowRunFilterName, TaskRunFilter

    config, exp_dir = cached_experiment
    code, modules = _loaded(config.parent, str(config), "--set", "learning.alpha_a=0.5")
    assert code == 0  # learn and what follows ran: the flow, Prefect
    assert "prefect" in modules
    code, modules = _loaded(config.parent, str(config), "--set", "learning.alpha_a=0.5")
    assert code == 0
    assert not [m for m in modules if m == "prefect" or m.startswith("prefect.")]
    summary = json.loads((exp_dir / "run_summary.json").read_text())
    assert {r["status"] for r in summary["stages"]} <= {"cached", "skipped"}
    assert (exp_dir / "runs" / f"{summary['stamp']}.json").is_file()
    assert "every stage comes from its cache" in Path(summary["log"]).read_text()

    # The background process records it: a flow run of that name whose task runs are all Cached.
    name = "cachedpath --set learning.alpha_a=0.5"
    cached_runs: list[str] = []
    deadline = time.monotonic() + 240
    with get_client(sync_client=True) as client:
        while time.monotonic() < deadline:
            runs = client.read_flow_runs(flow_run_filter=FlowRunFilter(name=FlowRunFilterName(any_=[name])))
            for run in runs:
                tasks = client.read_task_runs(flow_run_filter=FlowRunFilter(id={"any_": [run.id]}))
                states = {t.state_name for t in tasks}
                if run.state_name == "Completed" and tasks and states == {"Cached"}:
                    cached_runs.append(str(run.id))
            if cached_runs:
                break
            time.sleep(1)
        assert cached_runs, "the all-cached run was not recorded"
        kept = client.read_task_runs(
            task_run_filter=TaskRunFilter(), flow_run_filter=FlowRunFilter(id={"any_": cached_runs[:1]})
        )
    active = [r["stage"] for r in summary["stages"] if r["status"] == "cached"]
    assert sorted({t.name.rsplit("-", 1)[0] for t in kept}) == sorted(active)
