"""`capreq bench pipeline`: reruns from cache against the library call, each a fresh process.

Wall times include everything a user waits for: Python and Prefect imports, the project server when
it has to start, the flow, shutdown. The headline is the rerun ratio: a warm `capreq run CONFIG
--only learn` against `capreq casestudy CONFIG` (the same stages without Prefect, on the same cached
experiment), medians of alternated fresh processes with the server up; and the same ratio for the
first run of a session (the server stopped before each one, so its start-up counts), alternated
with them. In the same run it says where the time goes: the server's start-up and when, after the
run's own start, the server was launched and first answered (from its state file), the imports
(`python -X importtime` of one rerun, by top-level package) and the flow (the run summary's own
clock). The runs use a Prefect home of their own beside `out`, so the benchmark neither stops nor
fills the project's server; it imports no Prefect itself.
"""

from __future__ import annotations

import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from capreq.artifacts import SUMMARY_FILE
from capreq.bench._record import write_result
from capreq.config import load_config
from capreq.errors import CapreqError

TARGET_RERUN_RATIO = 2.0  # warm --only learn / casestudy, server up
TARGET_FIRST_RUN_RATIO = 3.0  # the same with the server's start-up
CLI = [sys.executable, "-m", "flows.cli"]
PROBE = [sys.executable, "-m", "flows.probe"]  # a one-task flow on the project server
SERVER_STATE = "capreq-server.json"  # the project server's state file in PREFECT_HOME (flows/server_files.py)
FIRST_RUN = "first --only learn (server start)"
LIBRARY = "casestudy (no Prefect)"
WARM = "warm --only learn"
SERVER_KEYS = ("start_s", "launched_after_s", "ready_after_s")  # medians over the first runs
IMPORT_LINE = re.compile(r"import time:\s+(\d+) \|\s+(\d+) \|(\s*)(\S+)")


def _timed(args: list[str], env: dict[str, str]) -> tuple[float, str]:
    """Wall seconds of one subprocess and its stderr; CapreqError with its output when it fails."""
    started = time.perf_counter()
    proc = subprocess.run(args, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - started
    if proc.returncode != 0:
        raise CapreqError(
            f"{' '.join(args[2:])} failed ({proc.returncode}):\n{proc.stdout[-1500:]}\n{proc.stderr[-1500:]}"
        )
    return seconds, proc.stderr


class _Runs:
    """Starts `capreq run` and `capreq casestudy` processes on one config and data dir."""

    def __init__(self, config: Path, data_dir: Path, env: dict[str, str]) -> None:
        self.config, self.data_dir, self.env = config, data_dir, env
        self.experiment_dir = data_dir / load_config(config).experiment

    def run(self, *flags: str, python: tuple[str, ...] = ()) -> dict[str, Any]:
        """One `capreq run` in a fresh process: its wall time and the flow's own stage summary."""
        args = [sys.executable, *python, *CLI[1:], "run", str(self.config), "--no-progress"]
        launched = time.time()
        wall, stderr = _timed([*args, "--set", f"data_dir={self.data_dir}", *flags], self.env)
        summary = json.loads((self.experiment_dir / SUMMARY_FILE).read_text())
        return {
            "wall_s": wall,
            "flow_s": summary["total_s"],
            "stages": {r["stage"]: [r["status"], round(r["seconds"], 3)] for r in summary["stages"]},
            "stderr": stderr if python else "",
            "launched": launched,
        }

    def first_run(self, home: Path) -> dict[str, Any]:
        """A `--only learn` that starts the server (stopped first); when it launched it and it answered."""
        self.server("stop")
        run = self.run("--only", "learn")
        state = json.loads((home / SERVER_STATE).read_text())
        launched = run.pop("launched")
        run["server"] = {
            "start_s": state["ready_at"] - state["started"],
            "launched_after_s": state["started"] - launched,
            "ready_after_s": state["ready_at"] - launched,
        }
        return run

    def casestudy(self) -> dict[str, Any]:
        """One `capreq casestudy` (the library call) in a fresh process on the same cached experiment."""
        args = [*CLI, "casestudy", str(self.config), "--set", f"data_dir={self.data_dir}"]
        return {"wall_s": _timed(args, self.env)[0]}

    def server(self, command: str) -> None:
        """`capreq server start|stop` on the bench's Prefect home."""
        _timed([*CLI, "server", command], self.env)


def run_pipeline_bench(config: Path, out: Path, repeats: int = 3) -> dict[str, Any]:
    """Measure, print the table, write `out` (JSON)."""
    load_at_start = [round(x, 2) for x in os.getloadavg()]
    data_dir = (out.parent / "pipeline_data").resolve()
    home = (out.parent / "pipeline_prefect").resolve()  # its own server and history
    shutil.rmtree(data_dir, ignore_errors=True)
    shutil.rmtree(home, ignore_errors=True)
    env = {k: v for k, v in os.environ.items() if k != "PREFECT_API_URL"}
    env.update(PREFECT_HOME=str(home), PREFECT_LOGGING_LEVEL="ERROR")
    console = Console()
    runs = _Runs(config, data_dir, env)
    measured: dict[str, list[dict[str, Any]]] = {}
    try:
        console.print(f"cold run of {config} into {data_dir} (starts the server) ...")
        measured["cold run"] = [runs.run()]
        console.print(f"warm, all cached x{repeats}; warm --from learn ...")
        measured["warm, all cached"] = [runs.run() for _ in range(repeats)]
        measured["warm --from learn"] = [runs.run("--from", "learn")]
        console.print(
            f"first --only learn of a session (server stopped), casestudy, warm --only learn: "
            f"alternated x{repeats} ..."
        )
        first, library, warm = FIRST_RUN, LIBRARY, WARM
        measured[first], measured[library], measured[warm] = [], [], []
        for _ in range(repeats):
            measured[first].append(runs.first_run(home))
            measured[library].append(runs.casestudy())
            measured[warm].append(runs.run("--only", "learn"))
        console.print("one warm --only learn under python -X importtime ...")
        traced = runs.run("--only", "learn", python=("-X", "importtime"))
        probe = [_timed(PROBE, env)[0] for _ in range(repeats)]
    finally:
        runs.server("stop")
    for rs in measured.values():
        for run in rs:
            run.pop("launched", None)
    result = _result(config, measured, probe, _imports(traced.pop("stderr")))
    result["machine"]["load_average_at_start"] = load_at_start
    write_result(result, out)
    console.print(_table(result))
    console.print(_ratios(result), markup=False, highlight=False)
    machine = result["machine"]
    console.print(
        f"wrote {out}; machine: {machine['cpus']} cores, load average {load_at_start} at start, "
        f"{machine['load_average_at_end']} at end (times are a record only at load < 1.5)"
    )
    return result


def _imports(stderr: str) -> dict[str, Any]:
    """`-X importtime` output: total seconds and the top-level packages that take most of it."""
    per_package: Counter[str] = Counter()
    total_us = 0
    for line in stderr.splitlines():
        match = IMPORT_LINE.match(line)
        if match:
            self_us = int(match.group(1))
            total_us += self_us
            per_package[match.group(4).split(".")[0]] += self_us
    top = {name: round(us / 1e6, 3) for name, us in per_package.most_common(10)}
    return {"total_s": round(total_us / 1e6, 3), "by_package_s": top}


# Stages each kind of run is expected to run (the rest come from cache or are skipped).
EXPECTED_RAN: dict[str, set[str] | None] = {
    "cold run": None,
    "warm, all cached": set(),
    "warm --from learn": {"learn", "allocate", "execute", "visualize"},
    FIRST_RUN: {"learn"},
    WARM: {"learn"},
}


def _unexpected(name: str, rs: list[dict[str, Any]]) -> str:
    """Stages that ran although the kind of run should have taken them from cache (e.g. code edited)."""
    expected = EXPECTED_RAN.get(name)
    if expected is None:
        return ""
    counts: Counter[str] = Counter(
        stage
        for run in rs
        for stage, (status, _) in run.get("stages", {}).items()
        if status == "ran" and stage not in expected
    )
    return ", ".join(f"{stage} x{n}" for stage, n in counts.items())


def _result(
    config: Path,
    runs: dict[str, list[dict[str, Any]]],
    probe: list[float],
    imports: dict[str, Any],
) -> dict[str, Any]:
    """The JSON document: median wall per kind, the rerun ratios, the shares, every raw run."""
    rows = [
        {
            "run": name,
            "wall_s": statistics.median(r["wall_s"] for r in rs),
            "flow_s": statistics.median(r["flow_s"] for r in rs) if "flow_s" in rs[0] else None,
            "n": len(rs),
            "unexpected_reruns": _unexpected(name, rs),
        }
        for name, rs in runs.items()
    ]
    rows.append(
        {"run": "prefect floor (1-task flow)", "wall_s": statistics.median(probe), "flow_s": None}
        | {"n": len(probe), "unexpected_reruns": ""}
    )
    wall = {row["run"]: row["wall_s"] for row in rows}
    library, warm, first = wall[LIBRARY], wall[WARM], wall[FIRST_RUN]
    flow = next(row["flow_s"] for row in rows if row["run"] == WARM)
    server = {key: statistics.median(r["server"][key] for r in runs[FIRST_RUN]) for key in SERVER_KEYS}
    return {
        "config": str(config),
        "rows": rows,
        "rerun_ratio": warm / library,
        "first_run_ratio": first / library,
        "target_rerun_ratio": TARGET_RERUN_RATIO,
        "target_first_run_ratio": TARGET_FIRST_RUN_RATIO,
        "meets_targets": warm / library <= TARGET_RERUN_RATIO and first / library <= TARGET_FIRST_RUN_RATIO,
        "shares": {
            "server_start_s": server["start_s"],
            "server_start_of_first_run": server["start_s"] / first,
            "server_launched_after_s": server["launched_after_s"],
            "server_ready_after_s": server["ready_after_s"],
            "first_run_after_server_ready_s": first - server["ready_after_s"],
            "imports_s": imports["total_s"],
            "imports_of_warm_run": imports["total_s"] / warm,
            "flow_s": flow,
            "flow_of_warm_run": flow / warm,
        },
        "imports_by_package_s": imports["by_package_s"],
        "runs": runs,
        "probe_s": probe,
        "machine": {
            "cpus": os.cpu_count(),
            "load_average_at_end": [round(x, 2) for x in os.getloadavg()],
            "python": platform.python_version(),
        },
    }


def _ratios(result: dict[str, Any]) -> str:
    """The lines under the table: the two ratios against their targets, and the shares."""
    shares = result["shares"]
    packages = ", ".join(f"{name} {s:.2f}" for name, s in list(result["imports_by_package_s"].items())[:6])
    return (
        f"rerun ratio (warm --only learn / casestudy): {result['rerun_ratio']:.2f}x "
        f"(target <= {result['target_rerun_ratio']:g}x); first run of a session: "
        f"{result['first_run_ratio']:.2f}x (target <= {result['target_first_run_ratio']:g}x)\n"
        f"first run: server launched {shares['server_launched_after_s']:.2f} s after the run started, "
        f"up {shares['server_start_s']:.1f} s later ({shares['server_start_of_first_run']:.0%} of the "
        f"first run), the run over {shares['first_run_after_server_ready_s']:.1f} s after that\n"
        f"warm run: imports {shares['imports_s']:.1f} s under -X importtime "
        f"({shares['imports_of_warm_run']:.0%} of a warm run: {packages}); "
        f"flow {shares['flow_s']:.1f} s ({shares['flow_of_warm_run']:.0%})"
    )


def _table(result: dict[str, Any]) -> Table:
    """The rows as a rich table."""
    table = Table(title=f"capreq bench pipeline: {result['config']}", title_justify="left")
    for column in ("run", "wall s (median)", "in flow s", "vs casestudy", "n", "unexpected reruns"):
        table.add_column(column, justify="left" if column in ("run", "unexpected reruns") else "right")
    library = next(row["wall_s"] for row in result["rows"] if row["run"] == LIBRARY)
    for row in result["rows"]:
        flow_s = "" if row["flow_s"] is None else f"{row['flow_s']:.1f}"
        table.add_row(
            row["run"],
            f"{row['wall_s']:.1f}",
            flow_s,
            f"{row['wall_s'] / library:.2f}x",
            str(row["n"]),
            row["unexpected_reruns"],
        )
    return table
