"""The simulate stage: every trial of every (task, team) row, across processes, resumable after a kill.

Each finished trial writes `trials.d/<task>/<team_id>/<trial>.json` (and its MCAP under `traces/`)
atomically; a restart reuses every row whose digest still matches, so only missing trials run again.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from capreq.config import ExperimentConfig
from capreq.errors import ConfigError, DataError
from capreq.io import file_digest, object_digest
from capreq.sim._evaluators import Evaluator, load_evaluator
from capreq.sim._preflight import check_simulation
from capreq.sim._rounds import Sweep, TeamState, execute
from capreq.space import team_id as make_team_id

SIM_VERSION = "1"  # bump when trial semantics change outside the physics modules
# Their code is in the digest (the settings are in it as values: see sim_digest).
PHYSICS_MODULES = ("_engine.py", "_state.py", "_strategy.py", "_behaviours.py", "_world.py")
# The trials table's columns (the agent-type count columns follow team_id).
TRIAL_COLUMNS = ("task", "team_id", "trial", "seed", "completion_s", "completed", "failure", "trace")
Progress = Callable[[int, int], None]  # progress(trials done, trials in total)


def sim_digest(config: ExperimentConfig, evaluator: Any = None) -> str:
    """What a trial's outcome depends on: physics, sim settings, task kinds, seed (not thresholds).

    Stored with every finished trial: a trial is reused on resume only while the digest matches.

    Parameters
    ----------
    config : ExperimentConfig
        Gives the seed, agent types, task kinds and the sim settings (without workers,
        log_traces and trials, which do not change an outcome).
    evaluator : Evaluator or str, optional
        A user evaluator replacing the simulator (its spelling or module:qualname is hashed).

    Returns
    -------
    str
        SHA-256 hex digest; it also covers the source of the physics modules.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> fewer = config.model_copy(update={"sim": config.sim.model_copy(update={"trials": 1})})
    >>> sim_digest(config) == sim_digest(fewer), sim_digest(config) == sim_digest(config, "cmd: ./rig")
    (True, False)
    """
    sim = config.sim.model_dump(mode="json")
    for key in ("workers", "log_traces", "trials"):
        sim.pop(key)
    return object_digest(
        {
            "version": SIM_VERSION,
            "code": physics_code_digest(),
            "seed": config.seed,
            "sim": sim,
            "agent_types": [a.model_dump(mode="json") for a in config.agent_types],
            "tasks": {t.name: t.kind for t in config.tasks},
            "evaluator": _evaluator_name(evaluator),
        }
    )


@functools.cache
def physics_code_digest() -> str:
    """Digest of the simulator's source: editing the physics invalidates stored trials."""
    here = Path(__file__).resolve().parent
    return object_digest([file_digest(here / name) for name in PHYSICS_MODULES])


def validate_teams(config: ExperimentConfig, teams: pd.DataFrame) -> None:
    """Name every bad row before any trial runs: unknown task, bad counts, a type the task forbids.

    Parameters
    ----------
    config : ExperimentConfig
        The agent types and tasks.
    teams : DataFrame
        The teams table: task, team_id and one count column per agent type.

    Raises
    ------
    DataError
        When a column is missing, counts are not non-negative integers with at least one agent,
        or a team_id disagrees with its counts.
    ConfigError
        When a task is unknown or a team holds an agent type its task does not allow.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> import pandas as pd
    >>> teams = pd.DataFrame({"task": ["look"], "team_id": ["1-0"], "scout": [1], "lifter": [0]})
    >>> validate_teams(config, teams)
    >>> validate_teams(config, teams.assign(team_id="1-1"))
    Traceback (most recent call last):
    ...
    capreq.errors.DataError: teams row 0: team_id '1-1' does not match counts 1-0
    """
    types = config.agent_type_names
    missing = [c for c in ("task", "team_id", *types) if c not in teams.columns]
    if missing:
        raise DataError(f"teams table: missing column(s) {missing}")
    tasks = {t.name: t for t in config.tasks}
    counts_table = teams[types].to_numpy(dtype=float)
    for row, (task_name, given_id, counts) in enumerate(
        zip(teams["task"], teams["team_id"], counts_table, strict=True)
    ):
        if task_name not in tasks:
            raise ConfigError(f"teams row {row}: unknown task {task_name!r}; known: {list(tasks)}")
        if any(np.isnan(c) or int(c) != c or c < 0 for c in counts) or counts.sum() == 0:
            raise DataError(
                f"teams row {row} ({task_name}): counts {counts.tolist()} must be "
                f"non-negative integers with at least one agent"
            )
        task = tasks[task_name]
        forbidden = [
            t
            for t, c in zip(types, counts, strict=True)
            if c and task.allowed_types is not None and t not in task.allowed_types
        ]
        if forbidden:
            raise ConfigError(
                f"teams row {row}: team {make_team_id(counts)} has {forbidden}, which task "
                f"{task_name!r} does not allow (allowed_types: {task.allowed_types})"
            )
        if given_id != make_team_id(counts):
            raise DataError(
                f"teams row {row}: team_id {given_id!r} does not match counts {make_team_id(counts)}"
            )


def run_sweep(
    config: ExperimentConfig,
    teams: pd.DataFrame,
    out_dir: Path,
    *,
    workers: int | None = None,
    progress: Progress | None = None,
    evaluator: Evaluator | str | None = None,
) -> pd.DataFrame:
    """The simulate stage: up to ``config.sim.trials`` trials of every (task, team) row, resumably.

    Each team runs in rounds of the fewest trials that could decide its label
    (``labeling.sequential``, `capreq.trials.StoppingRule`) and stops once decided; with ``none`` it
    runs all of them. Teams start lazily as workers free up, so nothing is built per trial up front.

    Each trial runs with `trial_seed` and writes its row to ``out_dir/trials.d/<task>/<team>/
    <trial>.json`` (and, with ``sim.log_traces``, its MCAP under ``out_dir/traces/``) as soon as it
    finishes; a rerun reuses every row whose `sim_digest` still matches and runs only the rest.

    Parameters
    ----------
    config : ExperimentConfig
        The experiment config.
    teams : DataFrame
        The teams table (`capreq.trials.sample_teams`); repeated (task, team_id) rows run once.
    out_dir : Path
        The experiment's folder.
    workers : int, optional
        Worker processes (default ``sim.workers``; 1, a single job or an unpicklable evaluator
        run in-process).
    progress : callable, optional
        Called as ``progress(done, total)`` after every trial (and once at the start); total is
        the most trials the teams could need, and when teams were decided early a last call
        reports (trials run, trials run).
    evaluator : Evaluator or str, optional
        Replaces the simulator (default ``sim.evaluator``); no MCAPs are written then.

    Returns
    -------
    DataFrame
        The trials table (`trials_frame`).

    Raises
    ------
    DataError, ConfigError
        When a team row is bad (see `validate_teams`) or the evaluator spelling is (see
        `load_evaluator`), before any trial runs. A trial that raises does not stop the sweep: its
        failure starts with `CRASH_PREFIX`.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> import pathlib
    >>> import tempfile
    >>> import numpy as np
    >>> from capreq.trials import sample_teams
    >>> teams = sample_teams(config, np.random.default_rng(0))
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     trials = run_sweep(config, teams, pathlib.Path(tmp))
    ...     calls = []
    ...     again = run_sweep(config, teams, pathlib.Path(tmp), progress=lambda *c: calls.append(c))
    >>> calls[0], calls[-1]  # all 17 reused; 10 teams x 2 at most, a first failure decides (curtail)
    ((17, 20), (17, 17))
    >>> len(trials), trials[["task", "team_id", "trial", "completed"]].tail(4).to_dict("list")
    ... # doctest: +NORMALIZE_WHITESPACE
    (17, {'task': ['look', 'fetch', 'fetch', 'fetch'], 'team_id': ['2-2', '0-1', '0-2', '0-2'],
          'trial': [1, 0, 0, 1], 'completed': [True, True, True, True]})
    >>> again.equals(trials)
    True
    """
    validate_teams(config, teams)
    out_dir = Path(out_dir)
    spec = evaluator if evaluator is not None else config.sim.evaluator
    check_simulation(config, spec)  # missing simulator fields, lifts nobody can do: before any trial
    if isinstance(spec, str):
        load_evaluator(spec, config.sim.evaluator_timeout_s)  # a bad spelling fails before any trial
    sweep = Sweep(config, out_dir, sim_digest(config, spec), config.sim.log_traces and spec is None)
    total = len(teams.drop_duplicates(["task", "team_id"])) * config.sim.trials
    states = (TeamState(task, team, counts) for task, team, counts in _unique_teams(config, teams))
    done, open_teams = sweep.start(states)
    if progress:
        progress(done, total)
    for _ in execute(config, sweep, iter(open_teams), spec, workers):
        done += 1
        if progress:
            progress(done, total)
    rows = [row for state in sweep.finished for row in state.rows]
    if progress and len(rows) != total:
        progress(len(rows), len(rows))  # the teams decided early: the trials that ran in all
    return trials_frame(config, rows)


def trials_frame(config: ExperimentConfig, rows: list[dict]) -> pd.DataFrame:
    """The trials table in config task order, then team, then trial.

    Parameters
    ----------
    config : ExperimentConfig
        The agent types and the task order.
    rows : list of dict
        Trial rows as the sweep stores them: task, team_id, counts, trial, seed, completion_s
        (None when not completed), completed, failure, trace.

    Returns
    -------
    DataFrame
        Columns task, team_id, one count column per agent type, then trial, seed, completion_s
        (NaN when not completed), completed, failure, trace (`TRIAL_COLUMNS`).

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> row = {"task": "look", "team_id": "1-0", "counts": [1, 0], "trial": 0, "seed": 5,
    ...        "completion_s": None, "completed": False, "failure": "time cap", "trace": ""}
    >>> trials_frame(config, [row]).to_dict("records")
    ... # doctest: +NORMALIZE_WHITESPACE
    [{'task': 'look', 'team_id': '1-0', 'scout': 1, 'lifter': 0, 'trial': 0, 'seed': 5,
      'completion_s': nan, 'completed': False, 'failure': 'time cap', 'trace': ''}]
    """
    types = config.agent_type_names
    order = {name: i for i, name in enumerate(config.task_names)}
    records = []
    for row in rows:
        rec = {"task": row["task"], "team_id": row["team_id"]}
        rec.update({t: int(n) for t, n in zip(types, row["counts"], strict=True)})
        completion = row["completion_s"]
        rec.update(
            trial=int(row["trial"]),
            seed=int(row["seed"]),
            completion_s=float("nan") if completion is None else float(completion),
            completed=bool(row["completed"]),
            failure=str(row["failure"]),
            trace=str(row["trace"]),
        )
        records.append(rec)
    columns = ["task", "team_id", *types, *TRIAL_COLUMNS[2:]]
    frame = pd.DataFrame.from_records(records, columns=columns)
    frame = frame.astype({"trial": "int64", "seed": "int64", "completion_s": "float64", "completed": bool})
    frame["_order"] = frame["task"].map(order)
    frame = frame.sort_values(["_order", "team_id", "trial"], kind="stable").drop(columns="_order")
    return frame.reset_index(drop=True)


# ---- internals ---------------------------------------------------------------------------------
def _unique_teams(config: ExperimentConfig, teams: pd.DataFrame) -> Iterator[tuple[str, str, tuple]]:
    """(task, team_id, counts) per distinct row."""
    unique = teams.drop_duplicates(["task", "team_id"])
    counts = unique[config.agent_type_names].to_numpy(dtype=int)
    for task, team, row in zip(unique["task"], unique["team_id"], counts, strict=True):
        yield str(task), str(team), tuple(int(c) for c in row)


def _evaluator_name(spec: Any) -> str | None:
    """A stable name of the evaluator for the digest."""
    if spec is None or isinstance(spec, str):
        return spec
    return f"{getattr(spec, '__module__', '?')}:{getattr(spec, '__qualname__', repr(spec))}"
