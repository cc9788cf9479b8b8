"""`capreq bench sim`: simulator throughput with and without MCAP logging, and the case-study sweep."""

from __future__ import annotations

import io
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from capreq.artifacts import TRACES_DIR
from capreq.bench._record import write_result
from capreq.config import ExperimentConfig
from capreq.sim import run_sweep, simulate_trial, trial_seed
from capreq.trials import sample_teams
from capreq.trials.trace import write_trial_mcap


def run_bench(
    config: ExperimentConfig,
    *,
    n_trials: int = 60,
    workers: int | None = None,
    sweep: bool = True,
    out: Path | None = None,
) -> dict[str, Any]:
    """Measure trials/s (in-process, logs off vs on), bytes per MCAP, and whole sweeps across processes.

    Up to `n_trials` teams of the config's sampled space are each simulated once without and once
    with an in-memory MCAP log; with `sweep`, the config's whole sweep (every team, every trial)
    also runs three times: one process without logs, one with, and `workers` processes with logs.

    Parameters
    ----------
    config : ExperimentConfig
        The experiment whose teams and simulator settings are measured.
    n_trials : int, default 60
        Teams simulated one trial each (fewer when the space is smaller).
    workers : int, optional
        Processes of the parallel sweep (default: `sim.workers`).
    sweep : bool, default True
        Also time the whole sweep (minutes for the case study).
    out : Path, optional
        Write the result as JSON here (data/bench/sim.json for `capreq bench sim`).

    Returns
    -------
    dict
        n_trials, trials_per_s_no_log, trials_per_s_log, ms_per_trial_*, log_overhead_ratio,
        bytes_per_trial_mean/_max, sim_steps_mean, and with `sweep` the sweep_* times and speedups.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> result = run_bench(config, n_trials=2, sweep=False)
    >>> result["n_trials"], result["trials_per_s_log"] > 0, "sweep_trials" in result
    (2, True, False)
    """
    teams = sample_teams(config, np.random.default_rng(config.seed))
    rows = teams.sample(n=min(n_trials, len(teams)), random_state=0, replace=False)
    jobs = [
        (
            config.task(r.task),
            tuple(int(getattr(r, t)) for t in config.agent_type_names),
            trial_seed(config.seed, r.task, r.team_id, 0),
        )
        for r in rows.itertuples(index=False)
    ]
    result: dict[str, Any] = {
        "n_trials": len(jobs),
        "cpus": os.cpu_count(),
        "note": "shared 2-core machine: absolute times are noisy, ratios less so",
    }
    start = time.perf_counter()
    records = [
        simulate_trial(config.agent_types, task, counts, seed, config.sim) for task, counts, seed in jobs
    ]
    plain = time.perf_counter() - start

    sizes = []
    start = time.perf_counter()
    for task, counts, seed in jobs:
        record = simulate_trial(config.agent_types, task, counts, seed, config.sim)
        buffer = io.BytesIO()
        write_trial_mcap(record, buffer, {"experiment": config.experiment})
        sizes.append(len(buffer.getvalue()))
    logged = time.perf_counter() - start
    result.update(
        trials_per_s_no_log=len(jobs) / plain,
        ms_per_trial_no_log=1000 * plain / len(jobs),
        trials_per_s_log=len(jobs) / logged,
        ms_per_trial_log=1000 * logged / len(jobs),
        log_overhead_ratio=logged / plain,
        bytes_per_trial_mean=float(np.mean(sizes)),
        bytes_per_trial_max=int(np.max(sizes)),
        sim_steps_mean=float(np.mean([len(r.times) for r in records])),
    )
    if sweep:
        result.update(_sweeps(config, teams, workers))
    if out is not None:
        write_result(result, out)
    return result


def _sweeps(config: ExperimentConfig, teams: Any, workers: int | None) -> dict[str, Any]:
    """Wall time of the whole case-study sweep: 1 process without logs (baseline) vs N with logs."""
    workers = workers or config.sim.workers
    n = len(teams) * config.sim.trials
    no_log = config.model_copy(update={"sim": config.sim.model_copy(update={"log_traces": False})})
    logs = config.model_copy(update={"sim": config.sim.model_copy(update={"log_traces": True})})
    with tempfile.TemporaryDirectory(prefix="capreq-bench-") as tmp:
        start = time.perf_counter()
        run_sweep(no_log, teams, Path(tmp) / "a", workers=1)
        base = time.perf_counter() - start
        start = time.perf_counter()
        run_sweep(logs, teams, Path(tmp) / "b", workers=1)
        serial_log = time.perf_counter() - start
        start = time.perf_counter()
        run_sweep(logs, teams, Path(tmp) / "c", workers=workers)
        full = time.perf_counter() - start
        trace_bytes = sum(p.stat().st_size for p in (Path(tmp) / "c" / TRACES_DIR).rglob("*.mcap"))
    return {
        "sweep_trials": n,
        "sweep_workers": workers,
        "sweep_s_1proc_no_log": base,
        "sweep_s_1proc_log": serial_log,
        "sweep_s_parallel_log": full,
        "sweep_speedup_vs_1proc_no_log": base / full,
        "sweep_parallel_speedup": serial_log / full,
        "sweep_trace_bytes": trace_bytes,
    }


def format_table(result: dict[str, Any]) -> str:
    """A markdown table of the benchmark's numbers."""
    lines = [
        "| measure | value |",
        "|---|---|",
        f"| trials/s, no log (1 process) | {result['trials_per_s_no_log']:.1f} "
        f"({result['ms_per_trial_no_log']:.1f} ms/trial) |",
        f"| trials/s, MCAP log (1 process) | {result['trials_per_s_log']:.1f} "
        f"({result['ms_per_trial_log']:.1f} ms/trial) |",
        f"| logging cost (log / no log) | {result['log_overhead_ratio']:.2f}x |",
        f"| MCAP bytes per trial (mean / max) | {result['bytes_per_trial_mean'] / 1024:.0f} KiB / "
        f"{result['bytes_per_trial_max'] / 1024:.0f} KiB |",
    ]
    if "sweep_trials" in result:
        lines += [
            f"| case-study sweep, 1 process, no log (baseline) | "
            f"{result['sweep_s_1proc_no_log']:.1f} s ({result['sweep_trials']} trials) |",
            f"| case-study sweep, 1 process, MCAP logs | {result['sweep_s_1proc_log']:.1f} s |",
            f"| case-study sweep, {result['sweep_workers']} processes, MCAP logs | "
            f"{result['sweep_s_parallel_log']:.1f} s ({result['sweep_parallel_speedup']:.2f}x the "
            f"1-process logged sweep, {result['sweep_speedup_vs_1proc_no_log']:.2f}x the baseline) |",
            f"| case-study traces on disk | {result['sweep_trace_bytes'] / 2**20:.1f} MiB |",
        ]
    return "\n".join(lines)
