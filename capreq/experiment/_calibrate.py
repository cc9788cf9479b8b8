"""Threshold calibration: run every team of every task, then pick thresholds the learned model can fit.

For each task we simulate its whole configuration space (config.sim.trials trials per team, seeded
independently of the experiment's own trials, see `calibration_seed`). Under the
labeling rule a team is valid at threshold T iff its `need`-th fastest trial is <= T (its "critical
time"), so the gaps between distinct critical times are the candidate thresholds (each placed in the
middle of its gap). A candidate is scored by the learned model's error rate on that task, both when
learning from the whole space and (averaged) when learning from random samples of the config's
`n_samples` per task, the way the case study learns. Coordinate descent over the tasks (capability rows
couple them) picks, per task, in this order of preference: error within `target_error`; labels that
two independent halves of the calibration trials (2 x config.sim.trials per team) agree on for all but
`target_error` of the teams (a threshold where trial noise decides would flip the experiment's own
labels); a valid share inside `share_range` (an informative boundary, not "everything is valid"); the
lowest error; the most stable labels; the share closest to one half; the widest gap.
`capreq calibrate CONFIG` prints the result.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from capreq.config import ExperimentConfig
from capreq.learn import CapabilityLearner
from capreq.sim import Progress, run_sweep
from capreq.space import team_id
from capreq.trials import required_successes, task_space

MAX_CANDIDATES = 30  # thresholds tried per task and pass (spread over its distinct critical times)


@dataclass(frozen=True)
class Calibration:
    """Suggested thresholds with the per-task statistics behind them (what `calibrate` returns).

    Attributes
    ----------
    thresholds : dict of str to float
        Task name -> suggested threshold_s (on the simulator clock's half-second grid).
    table : DataFrame
        Per task: teams, valid_share, error_space, error_samples, halves_disagree, the min /
        median / max of the per-team median times, threshold_s.
    trials : DataFrame
        Every calibration trial of every team.
    """

    thresholds: dict[str, float]
    table: pd.DataFrame  # task, teams, valid_share, error, min/median/max of per-team medians, threshold
    trials: pd.DataFrame  # every trial of every team


def calibration_seed(seed: int) -> int:
    """The base seed of the calibration trials: derived from, and independent of, the experiment's."""
    return int(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, 0xCA11B]).generate_state(1)[0])


def space_teams(config: ExperimentConfig) -> pd.DataFrame:
    """Every team of every task's configuration space, in the sample stage's table layout."""
    frames = []
    for task in config.tasks:
        teams = task_space(config, task).enumerate()
        frame = pd.DataFrame(teams, columns=config.agent_type_names)
        frame.insert(0, "team_id", [team_id(t) for t in teams])
        frame.insert(0, "task", task.name)
        frames.append(frame)
    return pd.concat(frames, ignore_index=True)


def critical_times(trials: pd.DataFrame, config: ExperimentConfig) -> pd.DataFrame:
    """Per (task, team): counts, the median time and the time the `need`-th fastest trial took."""
    lab = config.labeling
    rows = []
    for (task, team), group in trials.groupby(["task", "team_id"], sort=False):
        times = np.sort(np.where(group["completed"], group["completion_s"], np.inf))
        need = required_successes(len(times), lab.rule, lab.min_probability, lab.confidence)
        crit = times[need - 1] if need <= len(times) else np.inf
        row = {"task": task, "team_id": team, "median_s": float(np.median(times)), "critical_s": crit}
        row.update({t: int(group[t].iloc[0]) for t in config.agent_type_names})
        rows.append(row)
    return pd.DataFrame(rows)


def masks(config: ExperimentConfig) -> tuple[np.ndarray, np.ndarray]:
    """(capability_mask (C, K), requirement_mask (C, M)) from the config's sparsity prior."""
    caps, types, tasks = config.learning.capabilities, config.agent_type_names, config.task_names
    cap_mask = np.array([[t in config.learning.capability_mask.get(c, []) for t in types] for c in caps])
    req_mask = np.array([[c in config.learning.requirement_mask.get(m, []) for m in tasks] for c in caps])
    return cap_mask, req_mask


def calibrate(
    config: ExperimentConfig,
    out_dir: Path,
    *,
    workers: int | None = None,
    share_range: tuple[float, float] = (0.2, 0.9),
    target_error: float = 0.05,
    n_draws: int = 6,
    passes: int = 2,
    progress: Progress | None = None,
) -> Calibration:
    """Simulate every team (resumably, under out_dir) and suggest one threshold per task.

    The calibration trials are 2 x ``sim.trials`` per team of every task's whole space, seeded
    by `calibration_seed` (independent of the experiment's own trials) and without MCAP logs; the
    candidates and their order of preference are described in the module docstring.

    Parameters
    ----------
    config : ExperimentConfig
        The experiment config (its labeling rule, masks, learner weights and n_samples).
    out_dir : Path
        Where the calibration sweep keeps its trial rows (a rerun resumes).
    workers : int, optional
        Worker processes of the sweep (default ``sim.workers``).
    share_range : (float, float), default (0.2, 0.9)
        Preferred range of a task's valid share.
    target_error : float, default 0.05
        Learned-model error (and share of teams the two halves label differently) that counts
        as good enough.
    n_draws : int, default 6
        Random samples of ``n_samples`` teams per task to score each candidate on (0: the
        whole space only).
    passes : int, default 2
        Coordinate-descent passes over the tasks (stops early when nothing changes).
    progress : callable, optional
        ``progress(done, total)`` after every trial.

    Returns
    -------
    Calibration
        The thresholds, the per-task table and the trials.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> import pathlib
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     result = calibrate(config, pathlib.Path(tmp), n_draws=0, passes=1)
    >>> result.thresholds, len(result.trials)
    ({'look': 3.5, 'fetch': 12.5}, 40)
    >>> result.table[["task", "valid_share", "error_space"]].round(2).to_dict("records")
    ... # doctest: +NORMALIZE_WHITESPACE
    [{'task': 'look', 'valid_share': 0.75, 'error_space': 0.0},
     {'task': 'fetch', 'valid_share': 0.5, 'error_space': 0.0}]
    """
    # Independent trials: calibrating on the very trials the experiment later labels would tune the
    # thresholds to that one realisation of the noise.
    # Twice the trials, split in halves: a threshold whose labels differ between two independent
    # halves sits where trial noise decides, and the experiment's own trials would flip them.
    n = config.sim.trials
    quiet = config.model_copy(
        update={
            "seed": calibration_seed(config.seed),
            "sim": config.sim.model_copy(update={"log_traces": False, "trials": 2 * n}),
            # every trial runs: the thresholds are what is being chosen, so no label may stop a team
            "labeling": config.labeling.model_copy(update={"sequential": "none"}),
        }
    )
    trials = run_sweep(quiet, space_teams(config), out_dir, workers=workers, progress=progress)
    crit = critical_times(trials[trials["trial"] < n], config)
    other = critical_times(trials[trials["trial"] >= n], config)
    other = crit[["task", "team_id"]].merge(other, on=["task", "team_id"], how="left")
    fitter = _Fitter(config, crit, n_draws, other["critical_s"].to_numpy(dtype=float))
    thresholds = {task: fitter.neutral_threshold(task) for task in config.task_names}
    for _ in range(passes):
        changed = False
        for task in config.task_names:
            best = fitter.best_threshold(task, thresholds, share_range, target_error)
            changed |= best != thresholds[task]
            thresholds[task] = best
        if not changed:
            break
    thresholds = {task: _round_up(value) for task, value in thresholds.items()}
    return Calibration(thresholds, fitter.report(thresholds), trials)


class _Fitter:
    """Fits the learner on the whole space (and on samples of it) and scores its errors per task."""

    def __init__(
        self, config: ExperimentConfig, crit: pd.DataFrame, n_draws: int, critical_b: np.ndarray | None = None
    ) -> None:
        """Arrays of the whole space, the other half's critical times, and `n_draws` sample draws."""
        self.config, self.crit = config, crit
        self.critical_b = critical_b
        self.teams = crit[config.agent_type_names].to_numpy(dtype=float)
        self.task_idx = crit["task"].map({t: i for i, t in enumerate(config.task_names)}).to_numpy()
        self.critical = crit["critical_s"].to_numpy(dtype=float)
        self.cap_mask, self.req_mask = masks(config)
        rng = np.random.default_rng(np.random.SeedSequence([config.seed, 0xCA11B]))
        self.draws = [self._draw(rng) for _ in range(n_draws)]

    def _draw(self, rng: np.random.Generator) -> np.ndarray:
        """Row indices of one random sample: n_samples teams per task (all when unset)."""
        rows = []
        for m, task in enumerate(self.config.tasks):
            here = np.flatnonzero(self.task_idx == m)
            n = len(here) if task.n_samples is None else min(task.n_samples, len(here))
            rows.append(rng.choice(here, size=n, replace=False))
        return np.concatenate(rows)

    def labels(self, thresholds: dict[str, float], half_b: bool = False) -> np.ndarray:
        """Validity of every team under per-task thresholds (from the first or the second half)."""
        limits = np.array([thresholds[t] for t in self.config.task_names])[self.task_idx]
        critical = self.critical_b if half_b and self.critical_b is not None else self.critical
        return critical <= limits + 1e-9

    def disagreement(self, thresholds: dict[str, float]) -> np.ndarray:
        """(M,) share of each task's teams labelled differently by the two halves of the trials."""
        if self.critical_b is None:
            return np.zeros(len(self.config.task_names))
        differ = self.labels(thresholds) != self.labels(thresholds, half_b=True)
        return np.array([differ[self.task_idx == m].mean() for m in range(len(self.config.task_names))])

    def _errors_on(self, rows: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """(M,) error share per task of the model learned from `rows` and judged on them."""
        learning = self.config.learning
        teams, tasks, labels = self.teams[rows], self.task_idx[rows], valid[rows]
        learner = CapabilityLearner(
            self.cap_mask,
            self.req_mask,
            alpha_b=learning.alpha_b,
            alpha_a=learning.alpha_a,
            on_degenerate="report",
        )
        wrong = learner.fit(teams, tasks, labels).predict(teams, tasks) != labels
        return np.array(
            [
                wrong[tasks == m].mean() if (tasks == m).any() else 0.0
                for m in range(len(self.config.task_names))
            ]
        )

    def errors(self, thresholds: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
        """(whole-space error, mean sample error), each (M,); the whole space is judged on both halves."""
        valid = self.labels(thresholds)
        full = self._errors_on(np.arange(len(valid)), valid)
        if self.critical_b is not None:
            full = np.maximum(full, self._errors_on(np.arange(len(valid)), self.labels(thresholds, True)))
        sampled = (
            np.mean([self._errors_on(rows, valid) for rows in self.draws], axis=0) if self.draws else full
        )
        return full, sampled

    def neutral_threshold(self, task: str) -> float:
        """Start value: every team that ever finishes is valid, which constrains the shared
        capability rows least, so the first pass is not steered by the other tasks' start values."""
        here = self.critical[self.task_idx == self.config.task_names.index(task)]
        finite = here[np.isfinite(here)]
        return float(finite.max()) * 1.01 if finite.size else self.config.task(task).threshold_s

    def best_threshold(
        self, task: str, thresholds: dict[str, float], share_range: tuple[float, float], target_error: float
    ) -> float:
        """The preferred candidate for `task` with the other thresholds fixed (see module doc)."""
        m = self.config.task_names.index(task)
        here = self.critical[self.task_idx == m]
        own = np.sort(np.unique(here[np.isfinite(here)]))
        best, best_key = thresholds[task], None
        for pos in _spread(len(own) - 1, MAX_CANDIDATES):  # the slowest team stays invalid
            candidate = own[pos]
            share = float((here <= candidate + 1e-9).mean())
            upper = own[pos + 1]
            threshold = float(np.sqrt(candidate * upper))
            trial = {**thresholds, task: threshold}
            full, sampled = self.errors(trial)
            worst = float(max(full.max(), sampled.max()))
            unstable = float(self.disagreement(trial)[m])
            gap = float(np.log(upper / candidate))
            key = (
                worst > target_error + 1e-9,
                unstable > target_error + 1e-9,
                not share_range[0] <= share <= share_range[1],
                round(float(full.sum() + sampled.sum()), 9),
                round(unstable, 9),
                round(abs(share - 0.5), 9),
                -gap,
            )
            if best_key is None or key < best_key:
                best, best_key = threshold, key
        return best

    def report(self, thresholds: dict[str, float]) -> pd.DataFrame:
        """Per task: space size, valid share, errors, spread of per-team median times, threshold."""
        (full, sampled), valid = self.errors(thresholds), self.labels(thresholds)
        unstable = self.disagreement(thresholds)
        rows = []
        for m, task in enumerate(self.config.task_names):
            here = self.task_idx == m
            medians = self.crit["median_s"].to_numpy()[here]
            finite = medians[np.isfinite(medians)]
            rows.append(
                {
                    "task": task,
                    "teams": int(here.sum()),
                    "valid_share": float(valid[here].mean()),
                    "error_space": float(full[m]),
                    "error_samples": float(sampled[m]),
                    "halves_disagree": float(unstable[m]),
                    "min_median_s": float(finite.min()) if finite.size else np.nan,
                    "median_median_s": float(np.median(finite)) if finite.size else np.nan,
                    "max_median_s": float(finite.max()) if finite.size else np.nan,
                    "threshold_s": thresholds[task],
                }
            )
        return pd.DataFrame(rows)


def _spread(n: int, k: int) -> list[int]:
    """Up to k indices spread evenly over range(n) (all of them when n <= k)."""
    if n <= k:
        return list(range(n))
    return sorted(set(np.linspace(0, n - 1, k).round().astype(int).tolist()))


def _round_up(value: float, step: float = 0.5) -> float:
    """Thresholds are printed on the sim clock's half-second grid."""
    return float(np.ceil(value / step - 1e-9) * step)
