"""`capreq bench pipeline`: cold pipeline run vs warm reruns from cache, each a fresh `capreq run` process.

Wall times include everything a user waits for: Python and Prefect imports, Prefect's temporary server,
the flow, shutdown. The cold run (empty data dir) is the baseline the warm reruns are compared with; a
trivial one-task flow (`python -m flows.probe`) measures Prefect's fixed cost on this machine in the same
run. The benchmark only starts and times processes, so it imports no Prefect: the runs, the probe and
the server the "server running" runs talk to (`python -m flows.local_server`) are processes of their own.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from capreq.artifacts import SUMMARY_FILE
from capreq.bench._record import write_result
from capreq.config import load_config
from capreq.errors import CapreqError

TARGET_WARM_ONLY_LEARN_S = 15.0
PROBE = [sys.executable, "-m", "flows.probe"]  # a one-task flow on a temporary server
SERVER = [sys.executable, "-m", "flows.local_server"]  # a temporary server until its stdin closes


def _timed(args: list[str], env: dict[str, str]) -> float:
    """Wall seconds of one subprocess; CapreqError with its output when it fails."""
    started = time.perf_counter()
    proc = subprocess.run(args, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - started
    if proc.returncode != 0:
        raise CapreqError(
            f"{' '.join(args[2:])} failed ({proc.returncode}):\n{proc.stdout[-1500:]}\n{proc.stderr[-1500:]}"
        )
    return seconds


def _run(config: Path, data_dir: Path, env: dict[str, str], *flags: str) -> dict[str, Any]:
    """One `capreq run` in a fresh process: its wall time and the flow's own stage summary."""
    args = [
        sys.executable,
        "-m",
        "flows.cli",
        "run",
        str(config),
        "--no-progress",
        "--set",
        f"data_dir={data_dir}",
        *flags,
    ]
    wall = _timed(args, env)
    experiment = load_config(config).experiment
    summary = json.loads((data_dir / experiment / SUMMARY_FILE).read_text())
    return {
        "wall_s": wall,
        "flow_s": summary["total_s"],
        "stages": {r["stage"]: [r["status"], round(r["seconds"], 3)] for r in summary["stages"]},
    }


@contextmanager
def _running_server(env: dict[str, str]) -> Iterator[dict[str, str]]:
    """A temporary Prefect server for the block, in its own process; yields `env` pointed at it.

    The process prints the API's URL once the server answers and stops it when its stdin closes.
    """
    server = subprocess.Popen(SERVER, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert server.stdin is not None and server.stdout is not None
    try:
        api_url = server.stdout.readline().strip()
        if not api_url:
            raise CapreqError(f"the temporary Prefect server did not start ({server.wait()})")
        yield {**env, "PREFECT_API_URL": api_url}
    finally:
        server.stdin.close()
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()


def run_pipeline_bench(config: Path, out: Path, repeats: int = 2) -> dict[str, Any]:
    """Measure, print the table, write `out` (JSON)."""
    load_at_start = [round(x, 2) for x in os.getloadavg()]
    data_dir = (out.parent / "pipeline_data").resolve()
    shutil.rmtree(data_dir, ignore_errors=True)
    env = {**os.environ, "PREFECT_LOGGING_LEVEL": "ERROR"}
    console = Console()
    console.print(f"cold run of {config} into {data_dir} ...")
    runs: dict[str, list[dict[str, Any]]] = {"cold run": [_run(config, data_dir, env)]}
    kinds = {
        "warm --only learn": ("--only", "learn"),
        "warm, all cached": (),
        "warm --from learn": ("--from", "learn"),
    }
    for name, flags in kinds.items():
        console.print(f"{name} x{repeats} ...")
        runs[name] = [_run(config, data_dir, env, *flags) for _ in range(repeats)]
    console.print(f"warm --only learn against a running server x{repeats} ...")
    with _running_server(env) as served:
        runs["warm --only learn, server running"] = [
            _run(config, data_dir, served, "--only", "learn") for _ in range(repeats)
        ]
    probe = [_timed(PROBE, env) for _ in range(repeats)]
    result = _result(config, runs, probe)
    result["machine"]["load_average_at_start"] = load_at_start
    write_result(result, out)
    console.print(_table(result))
    machine = result["machine"]
    console.print(
        f"wrote {out}; machine: {machine['cpus']} cores, load average {load_at_start} at start, "
        f"{machine['load_average_at_end']} at end (a busy machine makes absolute times noisy)"
    )
    return result


# Stages each kind of run is expected to run (the rest come from cache or are skipped).
EXPECTED_RAN = {
    "cold run": None,
    "warm --only learn": {"learn"},
    "warm, all cached": set(),
    "warm --from learn": {"learn", "allocate", "execute", "visualize"},
    "warm --only learn, server running": {"learn"},
}


def _unexpected(name: str, rs: list[dict[str, Any]]) -> str:
    """Stages that ran although the kind of run should have taken them from cache (e.g. code edited)."""
    expected = EXPECTED_RAN.get(name)
    if expected is None:
        return ""
    counts: dict[str, int] = {}
    for run in rs:
        for stage, (status, _) in run["stages"].items():
            if status == "ran" and stage not in expected:
                counts[stage] = counts.get(stage, 0) + 1
    return ", ".join(f"{stage} x{n}" for stage, n in counts.items())


def _result(config: Path, runs: dict[str, list[dict[str, Any]]], probe: list[float]) -> dict[str, Any]:
    """The JSON document: median wall per kind, its ratio to the cold run, every raw run."""
    cold = runs["cold run"][0]["wall_s"]
    rows = [
        {
            "run": name,
            "wall_s": statistics.median(r["wall_s"] for r in rs),
            "flow_s": statistics.median(r["flow_s"] for r in rs),
            "n": len(rs),
            "unexpected_reruns": _unexpected(name, rs),
        }
        for name, rs in runs.items()
    ]
    rows.append(
        {
            "run": "prefect floor (1-task flow)",
            "wall_s": statistics.median(probe),
            "flow_s": None,
            "n": len(probe),
            "unexpected_reruns": "",
        }
    )
    for row in rows:
        row["vs_cold"] = row["wall_s"] / cold
    warm = next(r for r in rows if r["run"] == "warm --only learn")["wall_s"]
    return {
        "config": str(config),
        "rows": rows,
        "runs": runs,
        "probe_s": probe,
        "target_warm_only_learn_s": TARGET_WARM_ONLY_LEARN_S,
        "warm_only_learn_meets_target": warm <= TARGET_WARM_ONLY_LEARN_S,
        "machine": {
            "cpus": os.cpu_count(),
            "load_average_at_end": [round(x, 2) for x in os.getloadavg()],
            "python": platform.python_version(),
        },
    }


def _table(result: dict[str, Any]) -> Table:
    """The rows as a rich table."""
    table = Table(title=f"capreq bench pipeline: {result['config']}", title_justify="left")
    for column in ("run", "wall s (median)", "in flow s", "vs cold run", "n", "unexpected reruns"):
        table.add_column(column, justify="left" if column in ("run", "unexpected reruns") else "right")
    for row in result["rows"]:
        flow_s = "" if row["flow_s"] is None else f"{row['flow_s']:.1f}"
        table.add_row(
            row["run"],
            f"{row['wall_s']:.1f}",
            flow_s,
            f"{row['vs_cold']:.2f}x",
            str(row["n"]),
            row["unexpected_reruns"],
        )
    return table
