"""`capreq bench learn`: the learner against the naive cvxpy formulation, measured in the same run.

Per case and mode: median fit time of the reduced HiGHS learner and of the naive formulation (cvxpy,
every positive sample, no reduction), their ratio, both prediction errors, the largest objective
difference, and the peak memory of a case-7 entire-space run in a fresh subprocess.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import subprocess
import sys
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from capreq.bench._record import write_result
from capreq.experiment import CASES, GroundTruth, case_data
from capreq.learn import CapabilityLearner

TARGETS = {"case7_entire_s": 0.3, "case7_speedup": 100.0, "random_s": 0.2, "peak_mb": 1024.0}


def time_fits(
    truth: GroundTruth,
    train: tuple[np.ndarray, ...],
    test: tuple[np.ndarray, ...],
    repeats: int,
    **options: Any,
) -> dict[str, Any]:
    """Median fit time over `repeats` fits, the error on `test` and the objectives of the last fit."""
    times, cpu = [], []
    learner = CapabilityLearner(truth.capability_mask, truth.requirement_mask, **options)
    for _ in range(repeats):
        started = time.process_time()
        learner.fit(*train)
        cpu.append(time.process_time() - started)
        times.append(learner.fit_seconds_)
    predicted = learner.predict(test[0], test[1])
    return {
        "median_s": float(np.median(times)),
        "times_s": [float(t) for t in times],
        "median_cpu_s": float(np.median(cpu)),
        "error": float(np.mean(predicted != test[2])),
        "objective": learner.objective_.tolist(),
        "lp_rows": int(sum(learner.info_.get("rows", [0]))),
    }


def bench_case(
    case: int,
    seed: int,
    repeats: int,
    naive: bool,
    naive_repeats: int,
    naive_max_rows: int,
    negatives: bool = True,
) -> list[dict]:
    """Rows of the table for one case (entire and random mode)."""
    truth, sets = case_data(case, seed)
    rows = []
    for mode, train in sets.items():
        fast = time_fits(truth, train, sets["entire"], repeats)
        row = {
            "case": case,
            "mode": mode,
            "n_train": len(train[0]),
            "n_positive": int(train[2].sum()),
            "learner_s": fast["median_s"],
            "learner_cpu_s": fast["median_cpu_s"],
            "learner_times_s": fast["times_s"],
            "learner_error": fast["error"],
            "learner_rows": fast["lp_rows"],
            "naive_s": None,
            "naive_error": None,
            "naive_rows": None,
            "speedup": None,
            "max_objective_diff": None,
        }
        if negatives:
            # the learner that also excludes invalid teams, timed on the same data
            better = time_fits(truth, train, sets["entire"], repeats, use_negatives=True)
            row.update(negatives_s=better["median_s"], negatives_error=better["error"])
        if naive and len(train[0]) <= naive_max_rows:
            slow = time_fits(truth, train, sets["entire"], naive_repeats, backend="cvxpy")
            row.update(
                naive_s=slow["median_s"],
                naive_error=slow["error"],
                naive_rows=slow["lp_rows"],
                speedup=slow["median_s"] / fast["median_s"],
                max_objective_diff=float(np.max(np.abs(np.subtract(slow["objective"], fast["objective"])))),
            )
        rows.append(row)
    return rows


def peak_memory_mb(case: int = 7, seed: int = 0) -> dict:
    """Peak RSS (MB) of a fresh interpreter that draws case `case` and fits it on the entire space."""
    code = f"import capreq.bench.learn as b; b._memory_probe({case}, {seed})"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _peak_rss_mb() -> float:
    """This process's peak resident set (MB): VmHWM on Linux, else ru_maxrss.

    ru_maxrss alone can report the parent's size right after fork+exec on Linux, so VmHWM (the high
    water mark of this process's own address space) is preferred.
    """
    status = Path("/proc/self/status")
    if status.exists():
        for line in status.read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _memory_probe(case: int, seed: int) -> None:
    """Child side of peak_memory_mb: print {'peak_mb', 'baseline_mb', 'fit_s', ...} as JSON."""
    import scipy.optimize  # noqa: F401  (import cost belongs to the baseline, not the fit)

    baseline = _peak_rss_mb()
    truth, sets = case_data(case, seed)
    teams, tasks, valid = sets["entire"]
    data_mb = _peak_rss_mb()
    tracemalloc.start()  # numpy reports its buffers to tracemalloc: the fit's own peak allocation
    learner = CapabilityLearner(truth.capability_mask, truth.requirement_mask).fit(teams, tasks, valid)
    learner.predict(teams, tasks)
    fit_peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    print(
        json.dumps(
            {
                "case": case,
                "peak_mb": _peak_rss_mb(),
                "baseline_mb": baseline,
                "with_data_mb": data_mb,
                "fit_traced_peak_mb": fit_peak,
                "fit_s": learner.fit_seconds_,
                "n_train": len(teams),
            }
        )
    )


def run_bench(
    *,
    cases: list[int] | None = None,
    naive_cases: list[int] | None = None,
    repeats: int = 5,
    naive_repeats: int = 1,
    naive_max_rows: int = 400_000,
    seed: int = 0,
    memory: bool = True,
    out: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
    negatives: bool = True,
) -> dict:
    """Run the benchmark; write the JSON to `out` when given and return it.

    Per synthetic case and training mode (entire space, random subset): the median fit time and
    error of the reduced HiGHS learner, of the learner with negatives, and of the naive cvxpy
    formulation, the speedup and the largest objective difference; then the peak memory of a
    case-7 fit in a fresh interpreter, and which speed and memory targets were met. One tiny fit
    per backend runs first so that one-off imports are not timed.

    Parameters
    ----------
    cases : list of int, optional
        Synthetic cases 0-7 to run (default: all).
    naive_cases : list of int, optional
        Cases on which the naive cvxpy formulation is also timed (default: all).
    repeats : int, default 5
        Timed fits of the learner per case and mode.
    naive_repeats : int, default 1
        Timed fits of the naive formulation.
    naive_max_rows : int, default 400000
        Skip the naive formulation on training sets with more teams than this.
    seed : int, default 0
        Seed of the ground truth and the random subsets.
    memory : bool, default True
        Measure the peak memory (a subprocess of a few seconds).
    out : str or Path, optional
        Write the result as JSON here (data/bench/learn.json for `capreq bench learn`).
    progress : callable, optional
        Called with one line per finished case.
    negatives : bool, default True
        Also time the learner that learns from the invalid teams.

    Returns
    -------
    dict
        "machine" (platform, CPUs, load), "seed", "repeats", "naive_repeats", "rows" (one dict per
        case and mode), "memory" (None when not measured) and "targets".

    Examples
    --------
    A few seconds (the warm-up loads cvxpy):

    >>> result = run_bench(cases=[0], naive_cases=[], repeats=1, memory=False)  # doctest: +SKIP
    >>> [(row["case"], row["mode"]) for row in result["rows"]]  # doctest: +SKIP
    [(0, 'entire'), (0, 'random')]

    Targets a run did not measure (no case 7, no memory probe) are None:

    >>> check_targets({"rows": [], "memory": None})
    {'case7_entire_s': None, 'case7_speedup': None, 'random_s': None, 'peak_mb': None}
    """
    cases = list(CASES) if cases is None else cases
    naive_cases = list(CASES) if naive_cases is None else naive_cases
    load_before = os.getloadavg()
    _warm_up()
    rows = []
    for case in cases:
        started = time.perf_counter()
        rows.extend(
            bench_case(case, seed, repeats, case in naive_cases, naive_repeats, naive_max_rows, negatives)
        )
        if progress:
            progress(f"case {case}: {time.perf_counter() - started:.1f} s")
    result = {
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "load_before": load_before,
            "load_after": os.getloadavg(),
            "note": "shared 2-core machine: absolute times are noisy, ratios less so",
        },
        "seed": seed,
        "repeats": repeats,
        "naive_repeats": naive_repeats,
        "rows": rows,
        "memory": peak_memory_mb(7, seed) if memory else None,
    }
    result["targets"] = check_targets(result)
    if out is not None:
        write_result(result, out)
    return result


def _warm_up() -> None:
    """One tiny fit per backend so one-off imports are not timed."""
    for backend in ("highs", "cvxpy"):
        CapabilityLearner(np.ones((1, 2), bool), np.ones((1, 1), bool), backend=backend).fit(
            np.array([[1, 0], [0, 2]]), np.array([0, 0]), np.array([True, False])
        )


def check_targets(result: dict) -> dict:
    """Which of the speed and memory targets (TARGETS) this run met (None when not measured)."""
    rows = {(r["case"], r["mode"]): r for r in result["rows"]}
    entire7, random7 = rows.get((7, "entire")), rows.get((7, "random"))
    random_rows = [r["learner_s"] for r in result["rows"] if r["mode"] == "random"]
    memory = result.get("memory")
    return {
        "case7_entire_s": None
        if entire7 is None
        else {
            "value": entire7["learner_s"],
            "target": TARGETS["case7_entire_s"],
            "met": entire7["learner_s"] <= TARGETS["case7_entire_s"],
        },
        "case7_speedup": None
        if entire7 is None or entire7["speedup"] is None
        else {
            "value": entire7["speedup"],
            "target": TARGETS["case7_speedup"],
            "met": entire7["speedup"] >= TARGETS["case7_speedup"],
        },
        "random_s": None
        if random7 is None
        else {
            "value": max(random_rows),
            "target": TARGETS["random_s"],
            "met": max(random_rows) <= TARGETS["random_s"],
        },
        "peak_mb": None
        if memory is None
        else {
            "value": memory["peak_mb"],
            "target": TARGETS["peak_mb"],
            "met": memory["peak_mb"] < TARGETS["peak_mb"],
        },
    }


def format_table(result: dict) -> str:
    """The benchmark as a markdown table plus the targets and peak memory."""
    header = [
        "case",
        "mode",
        "train rows",
        "LP rows (reduced / naive)",
        "learner s (median)",
        "learner CPU s",
        "naive s (median)",
        "speed-up",
        "error learner %",
        "error naive %",
        "max |d objective|",
        "negatives s (median)",
        "error negatives %",
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]

    def num(value: float | None, fmt: str) -> str:
        return "-" if value is None else format(value, fmt)

    for r in result["rows"]:
        lines.append(
            " | ".join(
                [
                    f"| {r['case']}",
                    r["mode"],
                    str(r["n_train"]),
                    f"{r['learner_rows']} / {num(r['naive_rows'], 'd')}",
                    num(r["learner_s"], ".3f"),
                    num(r.get("learner_cpu_s"), ".3f"),
                    num(r["naive_s"], ".2f"),
                    num(r["speedup"], ".0f") + ("x" if r["speedup"] else ""),
                    num(100 * r["learner_error"], ".2f"),
                    num(None if r["naive_error"] is None else 100 * r["naive_error"], ".2f"),
                    num(r["max_objective_diff"], ".1e"),
                    num(r.get("negatives_s"), ".3f"),
                    num(None if r.get("negatives_error") is None else 100 * r["negatives_error"], ".3f"),
                ]
            )
            + " |"
        )
    memory = result.get("memory")
    if memory:
        lines.append(
            f"\nPeak RSS of a case-{memory['case']} entire-space run ({memory['n_train']} "
            f"teams) in a fresh process: {memory['peak_mb']:.0f} MB (interpreter with "
            f"numpy/scipy: {memory['baseline_mb']:.0f} MB; after drawing the ground truth "
            f"and labelling the space: {memory['with_data_mb']:.0f} MB; the fit + predict "
            f"alone allocate at most {memory['fit_traced_peak_mb']:.0f} MB)."
        )
    for name, check in result["targets"].items():
        if check:
            lines.append(
                f"- target {name}: {check['value']:.3g} vs {check['target']:g} -> "
                f"{'met' if check['met'] else 'MISSED'}"
            )
    load = result["machine"]
    lines.append(
        f"\nLoad average before/after: {load['load_before'][0]:.2f} / "
        f"{load['load_after'][0]:.2f} on {load['cpus']} CPUs ({load['note']})."
    )
    return "\n".join(lines)
