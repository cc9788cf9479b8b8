"""How sure is the learned model: a two-level bootstrap of the labels, refit, vertex-free summaries.

Level one resamples each team's trials with replacement and relabels it; with ``s`` successes in
``n`` trials that is a Binomial(n, s / n) success count against the rule's count threshold
(``required_successes``, which every labeling rule reduces to). Level two resamples the labelled
teams of each task with replacement. Each replicate is refit with `CapabilityLearner`. An LP often
has several optimal vertices, so A and b themselves are not compared across refits; what is reported
does not depend on the vertex found: the share of refits that accept a team (pi(y)) and, per
capability, task and agent type, b_ci / a_ck (how many type-k agents alone meet the requirement).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from typing import Any

import numpy as np
import pandas as pd

from capreq.errors import DataError, NotFittedError
from capreq.learn._learner import CapabilityLearner

DEFAULT_TOL = 1e-7
CHUNK = 8192  # teams per block in `acceptance`


class ModelBootstrap:
    """Refit the capability model on bootstrap replicates of its labelled teams.

    Parameters
    ----------
    capability_mask : (C, K) bool array
        Which agent types may hold each capability (as for `CapabilityLearner`).
    requirement_mask : (C, M) bool array
        Which capabilities each task may require.
    n_boot : int, default 200
        Number of refits.
    learner_options : dict, optional
        Keyword options of `CapabilityLearner` (alpha_b, alpha_a, backend, ...); ``on_degenerate``
        is always ``"report"``: a replicate in which a task keeps no valid team gets an infinite
        requirement, so that refit accepts no team for the task (it counts against pi).
    workers : int, default 1
        Processes to refit in when no `executor` is given (1: in this process).
    executor : concurrent.futures.Executor, optional
        Where to run the batches of refits (a process or thread pool of the caller's runner).
    random_state : int or numpy.random.Generator, optional
        Seed of the replicates; each refit gets its own child generator, so the result does not
        depend on the executor or the number of workers.

    Attributes
    ----------
    capabilities_ : (n_boot, C, K) array
        A of each refit.
    requirements_ : (n_boot, C, M) array
        b of each refit (inf where a task kept no valid team).
    degenerate_ : (n_boot, M) bool array
        Which tasks kept no valid team in each replicate.
    tol_ : float
        Slack on ``A y >= b`` used by `acceptance`.
    fit_seconds_ : float
        Wall time of `fit`.

    Examples
    --------
    >>> import numpy as np
    >>> teams = np.array([[1, 0], [2, 0], [0, 1], [0, 2]])
    >>> tasks = np.array([0, 0, 0, 0])
    >>> valid = np.array([False, True, False, True])
    >>> boot = ModelBootstrap(np.ones((1, 2), bool), np.ones((1, 1), bool), n_boot=20, random_state=0)
    >>> boot = boot.fit(teams, tasks, valid, n_trials=[5] * 4, n_success=[0, 5, 1, 4], required=[4] * 4)
    >>> boot.capabilities_.shape, boot.requirements_.shape
    ((20, 1, 2), (20, 1, 1))
    >>> pi = boot.acceptance(np.array([[2, 0], [3, 3]]), np.array([0, 0]))
    >>> bool(pi[1] >= pi[0])  # a larger team is accepted at least as often
    True
    """

    def __init__(
        self,
        capability_mask: np.ndarray,
        requirement_mask: np.ndarray,
        *,
        n_boot: int = 200,
        learner_options: dict[str, Any] | None = None,
        workers: int = 1,
        executor: Executor | None = None,
        random_state: int | np.random.Generator | None = None,
    ) -> None:
        """Store the patterns and options (checked by `fit`)."""
        self.capability_mask = capability_mask
        self.requirement_mask = requirement_mask
        self.n_boot = n_boot
        self.learner_options = learner_options
        self.workers = workers
        self.executor = executor
        self.random_state = random_state

    def fit(
        self,
        teams: np.ndarray,
        tasks: np.ndarray,
        valid: np.ndarray,
        *,
        n_trials: Sequence[int] | np.ndarray | None = None,
        n_success: Sequence[int] | np.ndarray | None = None,
        required: Sequence[int] | np.ndarray | None = None,
    ) -> ModelBootstrap:
        """Refit on `n_boot` replicates; with trial counts, each replicate relabels its teams first.

        Parameters
        ----------
        teams : (n, K) int array
            The labelled teams.
        tasks : (n,) int array
            Each team's task index.
        valid : (n,) bool array
            The labels (used as they are when no trial counts are given).
        n_trials, n_success, required : (n,) int arrays, optional
            Per team its trials, its successes and the successes its rule requires (the labels
            table's columns); all three or none.

        Returns
        -------
        ModelBootstrap
            self, fitted.

        Raises
        ------
        DataError
            When `n_boot` is not a positive integer, the arrays disagree in length, only some
            trial counts are given, or the options ask for level features or an inferred pattern.
        """
        started = time.perf_counter()
        if not isinstance(self.n_boot, int | np.integer) or self.n_boot < 1:
            raise DataError(f"n_boot must be a positive integer, got {self.n_boot!r}")
        learner_options = self.learner_options or {}
        if learner_options.get("features", "counts") != "counts" or learner_options.get("infer_pattern"):
            raise DataError(
                "ModelBootstrap refits cumulative models on fixed patterns: its acceptance is A @ y >= b, "
                "so learner_options cannot set features='levels' or infer_pattern=True"
            )
        data = _Data.build(teams, tasks, valid, n_trials, n_success, required)
        rng = self.random_state
        rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        children = rng.spawn(int(self.n_boot))
        masks = (np.asarray(self.capability_mask, bool), np.asarray(self.requirement_mask, bool))
        options = {**(self.learner_options or {}), "on_degenerate": "report"}
        batches = np.array_split(np.arange(len(children)), max(1, min(len(children), 4 * self.workers)))
        jobs = [(masks, options, data, [children[j] for j in batch]) for batch in batches if len(batch)]
        results = _run(jobs, self.executor, self.workers)
        self.capabilities_ = np.concatenate([r[0] for r in results])
        self.requirements_ = np.concatenate([r[1] for r in results])
        self.degenerate_ = np.concatenate([r[2] for r in results])
        self.tol_ = float(options.get("tol", DEFAULT_TOL))
        self.fit_seconds_ = time.perf_counter() - started
        return self

    def acceptance(self, teams: np.ndarray, tasks: np.ndarray) -> np.ndarray:
        """pi(y): the share of refits that predict each team valid for its task.

        Parameters
        ----------
        teams : (n, K) int array
            Teams (agents per type).
        tasks : (n,) int array
            Each team's task index.

        Returns
        -------
        (n,) float array
            Acceptance frequencies in [0, 1].
        """
        if not hasattr(self, "capabilities_"):
            raise NotFittedError("ModelBootstrap: call fit before acceptance")
        return acceptance(self.capabilities_, self.requirements_, teams, tasks, self.tol_)

    def agents_alone(self) -> np.ndarray:
        """(n_boot, C, M, K) b_ci / a_ck: type-k agents alone that meet requirement (c, i).

        0 where the task does not require the capability, inf where type k holds none of it (or
        the refit's requirement is infinite).
        """
        if not hasattr(self, "capabilities_"):
            raise NotFittedError("ModelBootstrap: call fit before agents_alone")
        return agents_alone(self.capabilities_, self.requirements_)


def acceptance(
    capabilities: np.ndarray, requirements: np.ndarray, teams: np.ndarray, tasks: np.ndarray, tol: float
) -> np.ndarray:
    """pi(y) from stacked samples: (S, C, K) A, (S, C, M) b, (n, K) teams, (n,) task indices."""
    teams = np.asarray(teams, dtype=float).reshape(-1, capabilities.shape[2])
    tasks = np.asarray(tasks, dtype=np.int64).reshape(-1)
    out = np.empty(len(teams))
    for lo in range(0, len(teams), CHUNK):  # chunks keep the (S, n, C) arrays small
        part = slice(lo, lo + CHUNK)
        have = np.einsum("sck,nk->snc", capabilities, teams[part])
        need = np.transpose(requirements[:, :, tasks[part]], (0, 2, 1))
        out[part] = np.all(have >= need - tol, axis=2).mean(axis=0)
    return out


def agents_alone(capabilities: np.ndarray, requirements: np.ndarray) -> np.ndarray:
    """(S, C, M, K) b_ci / a_ck (0 where b_ci = 0, inf where a_ck = 0 < b_ci)."""
    b = requirements[:, :, :, None]
    a = capabilities[:, :, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(b > 0, np.where(a > 0, b / np.where(a > 0, a, 1.0), np.inf), 0.0)
    return np.asarray(ratio, dtype=float)


def interval(samples: np.ndarray, level: float = 0.9, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Percentile interval (low, high) at `level` of samples along `axis` (inf-safe)."""
    tail = (1.0 - level) / 2.0 * 100.0
    low = np.percentile(samples, tail, axis=axis, method="lower")
    high = np.percentile(samples, 100.0 - tail, axis=axis, method="higher")
    return np.asarray(low, dtype=float), np.asarray(high, dtype=float)


class _Data:
    """The arrays one replicate is drawn from (a plain picklable holder)."""

    def __init__(self, teams: np.ndarray, tasks: np.ndarray, valid: np.ndarray, counts: np.ndarray | None):
        self.teams, self.tasks, self.valid, self.counts = teams, tasks, valid, counts
        self.groups = [np.flatnonzero(tasks == m) for m in np.unique(tasks)]

    @classmethod
    def build(
        cls,
        teams: Any,
        tasks: Any,
        valid: Any,
        n_trials: Any,
        n_success: Any,
        required: Any,
    ) -> _Data:
        """Check lengths; counts stacked as (n, 3) ints: trials, successes, required."""
        teams = np.asarray(teams, dtype=np.int64)
        tasks = np.asarray(tasks, dtype=np.int64).reshape(-1)
        valid = np.asarray(valid, dtype=bool).reshape(-1)
        if teams.ndim != 2 or not len(teams) == len(tasks) == len(valid):
            raise DataError(
                f"teams (n, K), tasks (n,) and valid (n,) must agree: got {teams.shape}, "
                f"{tasks.shape}, {valid.shape}"
            )
        given = [v is not None for v in (n_trials, n_success, required)]
        if any(given) and not all(given):
            raise DataError("n_trials, n_success and required: give all three or none")
        if not all(given):
            return cls(teams, tasks, valid, None)
        counts = np.stack(
            [np.asarray(v, dtype=np.int64).reshape(-1) for v in (n_trials, n_success, required)]
        )
        if counts.shape[1] != len(teams):
            raise DataError(f"trial counts have {counts.shape[1]} rows, teams has {len(teams)}")
        if np.any(counts[0] < 1) or np.any(counts[1] < 0) or np.any(counts[1] > counts[0]):
            raise DataError("trial counts: need n_trials >= 1 and 0 <= n_success <= n_trials")
        return cls(teams, tasks, valid, counts.T)

    def replicate(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One two-level replicate: relabel from resampled trials, then resample teams per task."""
        valid = self.valid
        if self.counts is not None:
            n, s, need = self.counts.T
            valid = rng.binomial(n, s / n) >= need
        rows = np.concatenate([rng.choice(group, size=len(group), replace=True) for group in self.groups])
        return self.teams[rows], self.tasks[rows], valid[rows]


def _refit_batch(
    job: tuple[tuple[np.ndarray, np.ndarray], dict[str, Any], _Data, list[np.random.Generator]],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Refit a batch of replicates: stacked A, b and which tasks kept no valid team."""
    (capability_mask, requirement_mask), options, data, rngs = job
    n_tasks = requirement_mask.shape[1]
    a_out, b_out, degenerate = [], [], []
    for rng in rngs:
        teams, tasks, valid = data.replicate(rng)
        learner = CapabilityLearner(capability_mask, requirement_mask, **options)
        learner.fit(teams, tasks, valid)
        a_out.append(learner.capabilities_)
        b_out.append(learner.requirements_)
        has_valid = np.bincount(tasks[valid], minlength=n_tasks) > 0
        degenerate.append(requirement_mask.any(axis=0) & ~has_valid)
    return np.stack(a_out), np.stack(b_out), np.stack(degenerate)


def _run(jobs: list[Any], executor: Executor | None, workers: int) -> list[Any]:
    """Run the batches on the executor, a fresh process pool, or here; results in batch order."""
    if executor is not None:
        return list(executor.map(_refit_batch, jobs))
    if workers > 1 and len(jobs) > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            return list(pool.map(_refit_batch, jobs))
    return [_refit_batch(job) for job in jobs]


def bootstrap_tables(
    boot: ModelBootstrap,
    teams: np.ndarray,
    tasks: np.ndarray,
    names: tuple[Sequence[str], Sequence[str], Sequence[str]],
    level: float = 0.9,
    labels: np.ndarray | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The two summaries: per (task, team) its pi(y), per (capability, task, type) b/a intervals.

    Parameters
    ----------
    boot : ModelBootstrap
        A fitted bootstrap.
    teams, tasks : arrays
        The teams to report pi for (usually the labelled ones) and their task indices.
    names : (agent_types, capabilities, tasks)
        The names of the model's axes.
    level : float, default 0.9
        Coverage of the percentile intervals.
    labels : (n,) bool array, optional
        The teams' labels, kept as a column ``valid``.

    Returns
    -------
    acceptance : DataFrame
        task, team_id (agents per type joined by dashes), pi (and valid with `labels`).
    agents : DataFrame
        capability, task, agent_type, median, low, high of b_ci / a_ck over the refits (only
        pairs the masks allow).
    """
    agent_types, capabilities, task_names = names
    pi = boot.acceptance(teams, tasks)
    accept = pd.DataFrame(
        {
            "task": [task_names[int(m)] for m in tasks],
            "team_id": ["-".join(map(str, map(int, row))) for row in np.asarray(teams)],
            "pi": pi,
        }
    )
    if labels is not None:
        accept["valid"] = np.asarray(labels, dtype=bool)
    ratio = boot.agents_alone()
    low, high = interval(ratio, level)
    median = np.median(ratio, axis=0)
    rows = []
    cap_mask = np.asarray(boot.capability_mask, bool)
    req_mask = np.asarray(boot.requirement_mask, bool)
    for c, k in zip(*map(list, np.nonzero(cap_mask)), strict=True):
        for m in map(int, np.flatnonzero(req_mask[c])):
            rows.append(
                {
                    "capability": capabilities[int(c)],
                    "task": task_names[m],
                    "agent_type": agent_types[int(k)],
                    "median": float(median[c, m, k]),
                    "low": float(low[c, m, k]),
                    "high": float(high[c, m, k]),
                }
            )
    return accept, pd.DataFrame(rows, columns=["capability", "task", "agent_type", "median", "low", "high"])
