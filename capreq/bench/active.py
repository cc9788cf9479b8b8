"""Benchmark: labelled teams needed to learn A, b to <= 0.5 % error, active selection vs random sampling.

    capreq bench active --cases 0-7 --seeds 1

For every case and seed the ground truth is drawn as `capreq evaluate` draws it. *Active*: an
`ActiveSampler` asks `batch` teams per task per round and is told their true labels, until its
learned model (A, b alone, not the implied labels) errs on at most `target` of the entire space.
*Random*: the same learner (with negatives) on random teams per task, at growing sizes, until the same
target. Both count labelled teams per task; the active sampler stops at `max_per_task`, random
sampling at 1000 per task, and a strategy that does not get there is censored (shown as ">").
Prints a markdown table and writes data/bench/active.json.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from capreq.bench._record import write_result
from capreq.experiment import GroundTruth, case_data
from capreq.experiment._sampling import active_error, fit_random, model_error
from capreq.learn import ActiveSampler, CapabilityLearner

RANDOM_SIZES = (10, 20, 30, 40, 50, 60, 75, 100, 125, 150, 200, 250, 300, 400, 500, 600, 800, 1000)


def active_needed(
    truth: GroundTruth, seed: int, target: float, batch: int, max_per_task: int, query: str = "proportional"
) -> tuple[float, list[tuple[float, float]], dict[str, Any]]:
    """Labelled teams per task the active sampler needs (inf: censored), its curve and what it did:
    why it stopped ("target"; "max_per_task"; "done": every team told or implied, yet the model
    fitted on the told labels still errs above the target), its implied labels (how many, how many
    wrong against the truth) and the sampler's own seconds per round (ask + tell, the learner's
    refit included; not the truth's labels nor the error measurement)."""
    test = truth.dataset()
    n_tasks = len(truth.spaces)
    sampler = ActiveSampler(
        truth.spaces, truth.capability_mask, truth.requirement_mask, seed=seed, query=query
    )
    curve: list[tuple[float, float]] = []
    seconds: list[float] = []
    needed = float("inf")
    while not sampler.done_ and sampler.n_told_ < max_per_task * n_tasks:
        start = time.perf_counter()
        tasks, teams = sampler.ask(batch * n_tasks)
        asked = time.perf_counter() - start
        labels = truth.labels(teams, tasks)
        start = time.perf_counter()
        sampler.tell(tasks, teams, labels)
        _ = sampler.learner_  # the learner refits when first used: its time is the round's too
        seconds.append(asked + time.perf_counter() - start)
        error = active_error(sampler, test)
        curve.append((sampler.n_told_ / n_tasks, error))
        if error <= target:
            needed = sampler.n_told_ / n_tasks
            break
    implied_teams, implied_tasks, implied_valid = sampler.implied_labels()
    wrong = int(np.sum(truth.labels(implied_teams, implied_tasks) != implied_valid))
    stopped = "target" if np.isfinite(needed) else "done" if sampler.done_ else "max_per_task"
    return (
        needed,
        curve,
        {
            "stopped": stopped,
            "told_per_task_at_stop": sampler.n_told_ / n_tasks,
            "error_at_stop": curve[-1][1] if curve else None,
            "implied": len(implied_valid),
            "implied_wrong": wrong,
            "round_s_mean": round(float(np.mean(seconds)), 3) if seconds else None,
            "round_s_max": round(float(np.max(seconds)), 3) if seconds else None,
        },
    )


def random_needed(
    truth: GroundTruth, seed: int, target: float, max_per_task: int
) -> tuple[float, list[tuple[float, float]]]:
    """Random teams per task needed (inf: not within max_per_task) and the curve."""
    test = truth.dataset()
    rng = np.random.default_rng([seed, 7])
    curve: list[tuple[float, float]] = []
    for size in (s for s in RANDOM_SIZES if s <= max_per_task):  # random fits are cheap: a larger cap
        learner, has_valid = fit_random(truth, size, rng)
        error = model_error(learner, has_valid, test)
        curve.append((float(size), error))
        if error <= target:
            return float(size), curve
    return float("inf"), curve


def run(
    cases: list[int],
    seeds: int = 1,
    *,
    target: float = 0.005,
    batch: int = 5,
    max_per_task: int = 300,
    out: str | Path = "data/bench/active.json",
    seed_start: int = 0,
    query: str = "proportional",
) -> dict[str, Any]:
    """Run the benchmark, print its table and write `out`; returns the result.

    Parameters
    ----------
    cases : list of int
        Synthetic cases (0-7).
    seeds : int, default 1
        Seeds per case.
    target : float, default 0.005
        Error of the learned model over the entire space to reach.
    batch : int, default 5
        Teams per task the active sampler asks per round.
    max_per_task : int, default 300
        Labelled teams per task at which the active sampler is censored (random sampling goes on
        to 1000 per task, or the whole space).
    out : str or Path
        The JSON file.
    seed_start : int, default 0
        The first seed (seeds ``seed_start, ..., seed_start + seeds - 1``).
    query : {"proportional", "disagreement", "range", "centre"}, default "proportional"
        The sampler's query (`ActiveSampler(query=...)`).

    Returns
    -------
    dict
        rows (case, seed, active, random, ratio, seconds, the sampler's seconds per round, implied
        labels and how many are wrong) and the mean ratio.
    """
    rows = []
    load_start = os.getloadavg()[0]  # the counts do not depend on it; the seconds do
    print(table_header())
    for case in cases:
        for seed in range(seed_start, seed_start + seeds):
            truth, _ = case_data(case, seed)
            start = time.perf_counter()
            active, active_curve, implied = active_needed(truth, seed, target, batch, max_per_task, query)
            active_s = time.perf_counter() - start
            start = time.perf_counter()
            rand, random_curve = random_needed(truth, seed, target, RANDOM_SIZES[-1])
            random_s = time.perf_counter() - start
            rows.append(
                {
                    "case": case,
                    "seed": seed,
                    "active_per_task": active,
                    "random_per_task": rand,
                    "ratio": active / rand if np.isfinite(active) and np.isfinite(rand) else None,
                    **_ratio_bounds(active, rand, implied["told_per_task_at_stop"], RANDOM_SIZES[-1]),
                    "active_s": round(active_s, 1),
                    "random_s": round(random_s, 1),
                    **implied,
                    "active_curve": active_curve,
                    "random_curve": random_curve,
                }
            )
            print(_row_text(rows[-1], max_per_task), flush=True)
    ratios = [r["ratio"] for r in rows if r["ratio"] is not None]
    censored = [f"case {r['case']} seed {r['seed']}: {r['stopped']}" for r in rows if r["ratio"] is None]
    result = {
        "target_error": target,
        "batch_per_task": batch,
        "max_per_task": max_per_task,
        "query": query,
        "rows": [{k: _finite(v) for k, v in r.items()} for r in rows],
        "mean_ratio": float(np.mean(ratios)) if ratios else None,  # over the uncensored rows
        "max_ratio": float(np.max(ratios)) if ratios else None,
        "censored": censored,
        "load_average": {"start": round(load_start, 2), "end": round(os.getloadavg()[0], 2)},
    }
    write_result(result, out)
    print(
        f"mean ratio active / random: {result['mean_ratio']} over {len(ratios)} of {len(rows)} runs"
        + (f"; censored (no ratio, bounds in the table): {'; '.join(censored)}" if censored else "")
    )
    return result


def _ratio_bounds(active: float, rand: float, told: float, random_cap: int) -> dict[str, float]:
    """A censored run's ratio as a bound: active did not get there with `told` teams per task (the
    ratio is above told / random), or random did not within `random_cap` (below active / cap)."""
    if not np.isfinite(active) and np.isfinite(rand):
        return {"ratio_above": told / rand}
    if np.isfinite(active) and not np.isfinite(rand):
        return {"ratio_below": active / random_cap}
    return {}


def _finite(value: Any) -> Any:
    """JSON-ready: a censored (infinite) count becomes None."""
    return None if isinstance(value, float) and not np.isfinite(value) else value


def table_header() -> str:
    """The markdown table's header lines."""
    return (
        "| case | seed | active (teams/task) | random (teams/task) | ratio | implied | wrong "
        "| active s | round s (mean / max) | random s |\n"
        "|---|---|---|---|---|---|---|---|---|---|"
    )


def _row_text(row: dict[str, Any], cap: int) -> str:
    """One markdown row (censored counts as >cap)."""

    def count(value: float) -> str:
        return f"{value:.0f}" if np.isfinite(value) else f">{cap}"

    ratio = "" if row["ratio"] is None else f"{row['ratio']:.2f}"
    if "ratio_above" in row:
        ratio = f">{row['ratio_above']:.2f} ({row['stopped']})"
    elif "ratio_below" in row:
        ratio = f"<{row['ratio_below']:.2f}"
    return (
        f"| {row['case']} | {row['seed']} | {count(row['active_per_task'])} "
        f"| {count(row['random_per_task'])} | {ratio} | {row['implied']} | {row['implied_wrong']} "
        f"| {row['active_s']} | {row.get('round_s_mean')} / {row.get('round_s_max')} | {row['random_s']} |"
    )


def run_case_study(
    config_path: str | Path,
    store: str | Path = "data/active_case_study",
    out: str | Path = "data/bench/active_case_study.json",
    batch: int = 1,
    query: str = "proportional",
    seeds: int = 1,
) -> dict[str, Any]:
    """The case study: the paper's scheme vs active selection with curtailed labels, on one trial store.

    Every team of every task's space is simulated N = ``sim.trials`` times (no logs; resumable in
    the trial store `store`), and labelled by the fixed rule: the reference (computed once: a rerun
    reads the stored trials). The paper's scheme is the config's
    sampled teams with all N trials each; active + sequential asks `batch` teams per task per round
    and gives each the first trials that decide it under curtail (trials are seeded by number, so
    these are exactly the trials a curtailed sweep would run). Both learn with the config's learner;
    the error is over every team of every space against the reference labels.
    """
    from capreq.config import load_config
    from capreq.learn import masks_from_config
    from capreq.sim import run_sweep
    from capreq.trials import StoppingRule, label_trials, sample_teams, sequential_decision, task_space

    config = load_config(config_path)
    config = config.model_copy(
        update={
            "labeling": config.labeling.model_copy(update={"sequential": "none"}),
            "sim": config.sim.model_copy(update={"log_traces": False}),
        }
    )
    types = config.agent_type_names
    spaces = [task_space(config, task) for task in config.tasks]
    every = _teams_table(config, spaces)
    trials = run_sweep(config, every, Path(store))
    reference = label_trials(trials, config)
    index = {name: i for i, name in enumerate(config.task_names)}
    ref_tasks = reference["task"].map(index).to_numpy()
    ref_teams = reference[types].to_numpy()
    ref_valid = reference["valid"].to_numpy()
    cap_mask, req_mask = masks_from_config(config)
    options: dict[str, Any] = {"alpha_b": config.learning.alpha_b, "alpha_a": config.learning.alpha_a}

    sampled = sample_teams(config, np.random.default_rng(config.seed))
    paper = reference.merge(sampled[["task", "team_id"]], on=["task", "team_id"])
    learner = CapabilityLearner(cap_mask, req_mask, use_negatives=config.learning.use_negatives, **options)
    learner.fit(paper[types].to_numpy(), paper["task"].map(index).to_numpy(), paper["valid"].to_numpy())
    paper_error = float(np.mean(learner.predict(ref_teams, ref_tasks) != ref_valid))

    curtail = StoppingRule("curtail", config.sim.trials, int(reference["required_successes"].iloc[0]))
    success = (
        trials.assign(
            ok=trials["completed"]
            & (trials["completion_s"] <= trials["task"].map({t.name: t.threshold_s for t in config.tasks}))
        )
        .sort_values("trial")
        .groupby(["task", "team_id"])["ok"]
        .apply(np.array)
        .to_dict()
    )
    runs: list[dict[str, Any]] = []
    for seed in range(config.seed, config.seed + seeds):
        sampler = ActiveSampler(spaces, cap_mask, req_mask, seed=seed, query=query, learner_options=options)
        curve = _curtailed_rounds(
            sampler,
            batch,
            lambda task, team: sequential_decision(
                curtail, success[(config.task_names[task], "-".join(map(str, team)))]
            ),
            (ref_teams, ref_tasks, ref_valid),
        )
        matched = next((point for point in curve if point["error"] <= paper_error), None)
        runs.append({"seed": seed, "final": curve[-1], "first_at_paper_error": matched, "curve": curve})
        print(f"seed {seed}: first round with error <= paper's:", matched, "final:", curve[-1], flush=True)
    reached = [run["first_at_paper_error"]["trials"] for run in runs if run["first_at_paper_error"]]
    result = {
        "config": str(config_path),
        "batch_per_task": batch,
        "query": query,
        "teams_in_spaces": len(reference),
        "reference_trials": len(trials),
        "paper": {"teams": len(paper), "trials": len(paper) * config.sim.trials, "error": paper_error},
        "active_curtail": runs[0],
        "trials_at_paper_error": {
            "per_seed": [
                run["first_at_paper_error"] and run["first_at_paper_error"]["trials"] for run in runs
            ],
            "mean": float(np.mean(reached)) if reached else None,
            "max": max(reached) if reached else None,
            "not_reached": len(runs) - len(reached),
        },
        "final_trials_mean": float(np.mean([run["final"]["trials"] for run in runs])),
        "final_error_mean": float(np.mean([run["final"]["error"] for run in runs])),
        "runs": [{k: v for k, v in run.items() if k != "curve"} for run in runs[1:]],
        "load_average": os.getloadavg()[0],  # nothing here is timed: the counts do not depend on it
    }
    write_result(result, out)
    print(json.dumps({k: v for k, v in result.items() if k not in ("active_curtail", "runs")}, indent=1))
    return result


def _curtailed_rounds(
    sampler: ActiveSampler,
    batch: int,
    decide: Any,
    reference: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> list[dict[str, Any]]:
    """Rounds of `batch` teams per task until every team is told or implied: per round the trials
    used so far, the teams told and the learned model's error against the reference labels.
    `decide(task, team)` is the (label, trials used) of a team's curtailed trials."""
    ref_teams, ref_tasks, ref_valid = reference
    used, curve = 0, []
    while not sampler.done_:
        tasks, teams = sampler.ask(batch * len(sampler.spaces))
        labels = []
        for task, team in zip(tasks, teams, strict=True):
            label, n = decide(int(task), team)
            labels.append(bool(label))
            used += n
        sampler.tell(tasks, teams, np.array(labels))
        error = 1.0
        if sampler.learner_ is not None:
            predicted = sampler.learner_.predict(ref_teams, ref_tasks) & sampler._has_valid[ref_tasks]
            error = float(np.mean(predicted != ref_valid))
        curve.append({"trials": used, "teams": sampler.n_told_, "error": error})
    return curve


def _teams_table(config: Any, spaces: list[Any]) -> Any:
    """Every team of every task's space as a teams table."""
    import pandas as pd

    frames = []
    for task, space in zip(config.tasks, spaces, strict=True):
        teams = space.enumerate()
        frame = pd.DataFrame(teams, columns=config.agent_type_names)
        frame.insert(0, "team_id", ["-".join(map(str, t)) for t in teams])
        frame.insert(0, "task", task.name)
        frames.append(frame)
    return pd.concat(frames, ignore_index=True)
