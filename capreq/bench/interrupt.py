"""`capreq bench interrupt`: how long Ctrl-C takes to stop a `capreq run` in the middle of simulate.

Each repeat starts `capreq run` on a small experiment (`capreq.config.example_config`, 100 trials per team,
two sweep workers) in its own process group, waits until trials are being written, sends SIGINT to the
group as a terminal's Ctrl-C does, and measures the seconds until the run has exited and until every
process it had started (the pool workers; not the shared project Prefect server, which stays up and is
stopped afterwards) is gone. The target is 5 s;
the result reports the median against it as a ratio.
"""

from __future__ import annotations

import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml
from rich.console import Console
from rich.table import Table

from capreq.artifacts import TRIAL_ROWS_DIR
from capreq.bench._record import write_result
from capreq.config import example_config
from capreq.errors import CapreqError
from capreq.pipeline import child_processes, finished_trials, process_running

TARGET_STOP_S = 5.0


def _config(data_dir: str) -> dict[str, Any]:
    """The example experiment, made long enough to be stopped mid-sweep."""
    raw = example_config().model_dump(mode="json")
    raw.update(experiment="interrupt_bench", data_dir=data_dir)
    raw["sim"].update(trials=100, workers=2, region_m=6.0, log_traces=False)
    return raw


def _one(folder: Path) -> dict[str, Any]:
    """One interrupted run: seconds to exit and to no process left, trials kept, exit code."""
    (folder / "bench.yaml").write_text(yaml.safe_dump(_config("scratch")))
    env = {k: v for k, v in os.environ.items() if k not in ("PREFECT_API_URL", "PREFECT_HOME")}
    env["PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS"] = "600"  # start-up is not what is measured
    run = subprocess.Popen(
        [str(Path(sys.executable).parent / "capreq"), "run", "bench.yaml", "--no-progress"],
        cwd=folder,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    rows = folder / "scratch" / "interrupt_bench" / TRIAL_ROWS_DIR
    while finished_trials(rows) < 4:
        if run.poll() is not None:
            _, err = run.communicate()
            raise CapreqError(f"the run ended before it could be stopped: {err[-1500:]!r}")
        time.sleep(0.1)
    # The project Prefect server this run started is shared and outlives it by design (flows/server.py).
    state = folder / ".prefect" / "capreq-server.json"
    server = json.loads(state.read_text())["pid"] if state.exists() else None
    spawned = [pid for pid in child_processes(run.pid) if pid != server]
    started = time.perf_counter()
    os.killpg(run.pid, signal.SIGINT)
    code = run.wait(timeout=120)
    exited = time.perf_counter() - started
    while any(process_running(pid) for pid in spawned) and time.perf_counter() - started < 60:
        time.sleep(0.05)
    all_stopped = time.perf_counter() - started
    capreq = str(Path(sys.executable).parent / "capreq")
    subprocess.run([capreq, "server", "stop"], cwd=folder, env=env, capture_output=True, timeout=120)
    return {
        "exit_code": code,
        "exit_s": exited,
        "all_stopped_s": all_stopped,
        "processes": len(spawned),
        "trials_kept": finished_trials(rows),
    }


def run_interrupt_bench(out: Path, repeats: int = 1) -> dict[str, Any]:
    """Run the repeats, print the table, write the numbers to `out`; the result."""
    if not sys.platform.startswith("linux"):
        raise CapreqError("bench interrupt reads /proc: Linux only")
    runs = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory(prefix="capreq-interrupt-") as tmp:
            runs.append(_one(Path(tmp)))
    median = statistics.median(r["all_stopped_s"] for r in runs)
    result = {
        "target_stop_s": TARGET_STOP_S,
        "median_all_stopped_s": median,
        "ratio_to_target": median / TARGET_STOP_S,
        "load_average_1m": os.getloadavg()[0],
        "runs": runs,
    }
    write_result(result, out)
    table = Table(title=f"Ctrl-C during simulate (target {TARGET_STOP_S:.0f} s)", title_justify="left")
    for column in ("run", "exit code", "exited", "all stopped", "processes", "trials kept"):
        table.add_column(column, justify="right")
    for i, r in enumerate(runs):
        table.add_row(
            str(i + 1),
            str(r["exit_code"]),
            f"{r['exit_s']:.2f} s",
            f"{r['all_stopped_s']:.2f} s",
            str(r["processes"]),
            str(r["trials_kept"]),
        )
    Console().print(table)
    Console().print(f"median {median:.2f} s = {median / TARGET_STOP_S:.2f} x target; written to {out}")
    return result
