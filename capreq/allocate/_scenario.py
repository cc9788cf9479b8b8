"""The allocation scenario: depot and task places, fleet, weights; builds the AllocationProblem and tables."""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from capreq.allocate._problem import AllocationProblem, AllocationResult
from capreq.artifacts import artifact_path
from capreq.config import AllocationConfig, ExperimentConfig, require_plan_fields
from capreq.errors import ConfigError, DataError
from capreq.io import read_json
from capreq.model import CapabilityModel, load_model

# The paper's learned model (Fu et al., Tables IV-V): A^T rows are agent types 1-5, b^T rows tasks 1-5.
PAPER_CAPABILITIES = ("P", "ML", "MH", "P2", "ML2")
PAPER_A_T = ((1, 0, 0, 1, 0), (2, 0, 0, 1, 0), (1, 0, 0, 1, 0), (1, 2, 0, 1, 1), (2, 1, 1, 1, 1))
PAPER_B_T = ((2, 0, 0, 0, 0), (0, 4, 0, 0, 0), (0, 3, 1, 0, 0), (0, 0, 3, 0, 0), (0, 0, 0, 2, 1))


# The `allocation:` section's old name: it is validated with the config now (capreq.config).
ScenarioConfig = AllocationConfig


@dataclass(frozen=True)
class Scenario:
    """Node names and places for maps: tasks 0..M-1, then s and u (both at the depot)."""

    node_names: tuple[str, ...]
    locations: np.ndarray  # (M+2, 2) m
    area_m: float
    agent_types: tuple[str, ...]
    distances: np.ndarray  # (M+2, M+2) m


def scenario_config(config: ExperimentConfig) -> AllocationConfig:
    """The config's `allocation:` section, which was validated when the config was read.

    Parameters
    ----------
    config : ExperimentConfig
        An experiment config with an `allocation:` section.

    Returns
    -------
    AllocationConfig
        ``config.allocation``: its defaults filled in (depot (15, 0) in a 30 m area, 4 agents per
        type, HiGHS, the "strong" formulation, 60 s), its names checked against the config's.

    Raises
    ------
    ConfigError
        When the config has no `allocation` section.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config(allocation={"task_locations": {"look": [15.0, 10.0], "fetch": [15.0, 20.0]}})
    >>> scen = scenario_config(config)
    >>> scen.depot, scen.task_locations, scen.fleet, scen.solver, scen.formulation
    ((15.0, 0.0), {'look': (15.0, 10.0), 'fetch': (15.0, 20.0)}, 4, 'highs', 'strong')
    >>> scenario_config(example_config())
    Traceback (most recent call last):
    ...
    capreq.errors.ConfigError: the config has no `allocation` section
    """
    if config.allocation is None:
        raise ConfigError("the config has no `allocation` section")
    return config.allocation


def build_problem(config: ExperimentConfig, model: CapabilityModel) -> tuple[AllocationProblem, Scenario]:
    """The AllocationProblem of a config's scenario with a learned (or the paper's) model.

    Travel times and energies come from the straight-line distances between the places of
    `allocation:` and each agent type's `speed_mps` and `energy_per_m`; every agent stays a task's
    `threshold_s` at it; the team cap is `allocation.max_team_size`, else `sampling.max_team_size`.

    Parameters
    ----------
    config : ExperimentConfig
        An experiment config with an `allocation:` section (see `scenario_config`).
    model : CapabilityModel
        A and b, with the config's agent types and tasks in the config's order.

    Returns
    -------
    problem : AllocationProblem
        The problem, named after the config's agent types, tasks and the model's capabilities.
    scenario : Scenario
        Node names (tasks, "s", "u"), places, area and distances, for maps.

    Raises
    ------
    ConfigError
        When the config has no allocation section, or an agent type has no `speed_mps`.
    DataError
        When the model's agent types or tasks differ from the config's.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config(allocation={"task_locations": {"look": [15.0, 10.0], "fetch": [15.0, 20.0]}})
    >>> from capreq.model import CapabilityModel
    >>> A, b = [[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.0], [0.0, 2.0]]
    >>> model = CapabilityModel(("scout", "lifter"), ("P", "ML"), ("look", "fetch"), A, b)
    >>> problem, scenario = build_problem(config, model)
    >>> scenario.node_names, scenario.distances[2].tolist()  # 10 m from the depot to look, 20 m to fetch
    (('look', 'fetch', 's', 'u'), [10.0, 20.0, 0.0, 0.0])
    >>> problem.travel_time[:, 2].tolist()  # from the depot: the scout at 1 m/s, the lifter at 0.5 m/s
    [[10.0, 20.0, 0.0, 0.0], [20.0, 40.0, 0.0, 0.0]]
    >>> problem.task_time.tolist(), problem.fleet.tolist()
    ([[3.5, 15.0], [3.5, 15.0]], [4, 4])
    """
    scen = scenario_config(config)
    require_plan_fields(config)  # travel times need every type's speed_mps
    types, tasks = config.agent_type_names, config.task_names
    if list(model.agent_types) != types:
        raise DataError(f"model agent types {list(model.agent_types)} differ from the config's {types}")
    if list(model.tasks) != tasks:
        raise DataError(f"model tasks {list(model.tasks)} differ from the config's {tasks}")
    places = np.array([scen.task_locations[t] for t in tasks] + [scen.depot, scen.depot], dtype=float)
    dist = np.linalg.norm(places[:, None, :] - places[None, :, :], axis=-1)
    speed = np.array([a.speed_mps for a in config.agent_types])
    per_m = np.array([a.energy_per_m for a in config.agent_types])
    threshold = np.array([config.task(t).threshold_s for t in tasks])
    cap = scen.max_team_size if scen.max_team_size is not None else config.sampling.max_team_size
    problem = AllocationProblem(
        capabilities=model.A,
        requirements=model.b,
        fleet=_per_type(scen.fleet, types),
        travel_time=dist[None] / speed[:, None, None],
        task_time=np.repeat(threshold[None], len(types), 0),
        travel_energy=dist[None] * per_m[:, None, None],
        energy_limit=_per_type(scen.energy_limit, types),
        energy_weight=scen.energy_weight,
        time_weight=scen.time_weight,
        max_team_size=cap,
        horizon_s=scen.horizon_s,
        energy_model=scen.energy_model,
        agent_types=tuple(types),
        task_names=tuple(tasks),
        capability_names=tuple(model.capabilities),
        tol=model.tol,
        levels=model.levels,  # None for a cumulative model
    )
    names = (*tasks, "s", "u")
    return problem, Scenario(names, places, scen.area_m, tuple(types), dist)


def _per_type(value: dict[str, Any] | float, types: list[str]) -> np.ndarray:
    """A per-type array from one number or a name -> value mapping (covering every type: checked at load)."""
    if not isinstance(value, dict):
        return np.full(len(types), value)
    return np.array([value[t] for t in types])


def load_plan(
    config: ExperimentConfig, exp_dir: str | Path | None = None
) -> tuple[Scenario, AllocationProblem, AllocationResult]:
    """(scenario, problem, result) of an experiment's plan: its learned model and allocation_report.json.

    The problem is rebuilt from the config and the learned model (`build_problem`), the result read
    from the allocate stage's report; the execute and visualize stages and the viewers use this.

    Parameters
    ----------
    config : ExperimentConfig
        The experiment config, with an `allocation:` section.
    exp_dir : str or Path, optional
        The experiment's folder (default ``config.experiment_dir()``).

    Returns
    -------
    scenario : Scenario
        Node names, places and distances, for maps.
    problem : AllocationProblem
        The problem the plan solves.
    result : AllocationResult
        The plan, as the allocate stage wrote it.

    Raises
    ------
    DataError
        When the config has no `allocation` section, or the folder holds no allocation report or no
        learned model (model.json, else the capability and requirement tables).

    Examples
    --------
    >>> import tempfile
    >>> from capreq.config import example_config
    >>> config = example_config(allocation={"task_locations": {"look": [15.0, 10.0], "fetch": [15.0, 20.0]}})
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     load_plan(config, tmp)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    capreq.errors.DataError: .../allocation_report.json: not found; run the allocate stage first
    """
    if config.allocation is None:
        raise DataError(f"config {config.experiment}: no `allocation` section, so there is no plan")
    exp_dir = config.experiment_dir() if exp_dir is None else Path(exp_dir)
    report = artifact_path(exp_dir, "allocation_report")
    if not report.exists():
        raise DataError(f"{report}: not found; run the allocate stage first")
    problem, scenario = build_problem(config, load_model(exp_dir))
    return scenario, problem, AllocationResult.from_dict(read_json(report))


def paper_model(config: ExperimentConfig) -> CapabilityModel:
    """The paper's Tables IV-V as a CapabilityModel named after the config's 5 agent types and tasks.

    Parameters
    ----------
    config : ExperimentConfig
        A config with exactly 5 agent types and 5 tasks, in the paper's order.

    Returns
    -------
    CapabilityModel
        A (5 capabilities x 5 types) and b (5 capabilities x 5 tasks) of Fu et al., capabilities
        named as in PAPER_CAPABILITIES.

    Raises
    ------
    ConfigError
        When the config does not have 5 agent types and 5 tasks.
    """
    types, tasks = config.agent_type_names, config.task_names
    if len(types) != 5 or len(tasks) != 5:
        raise ConfigError(
            f"--paper-tables needs the paper's 5 agent types and 5 tasks, "
            f"the config has {len(types)} and {len(tasks)}"
        )
    return CapabilityModel(
        tuple(types),
        PAPER_CAPABILITIES,
        tuple(tasks),
        np.array(PAPER_A_T, float).T,
        np.array(PAPER_B_T, float).T,
        meta={"source": "Fu et al., Tables IV-V"},
    )


def plan_tables(
    result: AllocationResult, problem: AllocationProblem, config: ExperimentConfig | None = None
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(plan: task, agent_type, count) and (routes: agent, agent_type, leg, from, to, depart_s, arrive_s).

    The allocate stage writes them as plan.parquet and routes.parquet.

    Parameters
    ----------
    result : AllocationResult
        A result with a plan.
    problem : AllocationProblem
        Its problem, whose names label the rows.
    config : ExperimentConfig, optional
        Unused (the names come from the problem); accepted for the callers that pass it.

    Returns
    -------
    plan : DataFrame
        One row per task and agent type in its team: task, agent_type, count.
    routes : DataFrame
        One row per leg of every agent ("scout#1", "scout#2", ... per type): agent, agent_type,
        leg, from, to (node names; "s" and "u" are the depots), depart_s, arrive_s. An agent
        leaves a task when the task's start time plus its task time has passed.

    Examples
    --------
    Two scouts on a task 10 m from the depot, 20 s away, that starts at 20 s and lasts 60 s:

    >>> import numpy as np
    >>> from capreq.allocate import AllocationProblem, AllocationResult
    >>> legs = np.array([[[0.0, 20.0, 20.0], [20.0, 0.0, 0.0], [20.0, 0.0, 0.0]]])
    >>> problem = AllocationProblem(
    ...     [[1.0]], [[2.0]], [4], legs, [[60.0]], legs, [300.0], agent_types=("scout",), task_names=("look",)
    ... )
    >>> result = AllocationResult(
    ...     "optimal", 140.0, 140.0, 0.0, 0.03, np.array([[2]]), [(0, [1, 0, 2]), (0, [1, 0, 2])],
    ...     np.array([20.0]), 100.0, energy=40.0,
    ... )
    >>> plan, routes = plan_tables(result, problem)
    >>> plan.to_dict("records")
    [{'task': 'look', 'agent_type': 'scout', 'count': 2}]
    >>> routes[routes["agent"] == "scout#1"].values.tolist()
    [['scout#1', 'scout', 0, 's', 'look', 0.0, 20.0], ['scout#1', 'scout', 1, 'look', 'u', 80.0, 100.0]]
    """
    del config  # names come from the problem (build_problem copies them from the config)
    plan_rows = [
        {"task": problem.task_name(i), "agent_type": problem.type_name(k), "count": int(result.teams[k, i])}
        for i in range(problem.n_tasks)
        for k in range(problem.n_types)
        if result.teams[k, i] > 0
    ]
    route_rows = []
    per_type: dict[int, int] = {}
    for k, path in result.routes:
        per_type[k] = per_type.get(k, 0) + 1
        agent = f"{problem.type_name(k)}#{per_type[k]}"
        for leg, (a, b) in enumerate(itertools.pairwise(path)):
            depart = 0.0 if a == problem.start else float(result.start_times[a] + problem.task_time[k, a])
            route_rows.append(
                {
                    "agent": agent,
                    "agent_type": problem.type_name(k),
                    "leg": leg,
                    "from": problem.node_name(a),
                    "to": problem.node_name(b),
                    "depart_s": depart,
                    "arrive_s": depart + float(problem.travel_time[k, a, b]),
                }
            )
    plan = pd.DataFrame(plan_rows, columns=["task", "agent_type", "count"])
    routes = pd.DataFrame(
        route_rows, columns=["agent", "agent_type", "leg", "from", "to", "depart_s", "arrive_s"]
    )
    return plan, routes


def schedule_table(result: AllocationResult, problem: AllocationProblem) -> pd.DataFrame:
    """task, start_s, end_s (start + longest task time of its team), team as text.

    Parameters
    ----------
    result : AllocationResult
        A result with a plan.
    problem : AllocationProblem
        Its problem, whose names label the rows.

    Returns
    -------
    DataFrame
        One row per task: task, start_s, end_s and team (e.g. "2 scout"; "-" for no team).
    """
    rows = []
    for i in range(problem.n_tasks):
        team = result.teams[:, i]
        members = [k for k in range(problem.n_types) if team[k] > 0]
        length = max((problem.task_time[k, i] for k in members), default=0.0)
        rows.append(
            {
                "task": problem.task_name(i),
                "start_s": float(result.start_times[i]),
                "end_s": float(result.start_times[i] + length),
                "team": ", ".join(f"{team[k]} {problem.type_name(k)}" for k in members) or "-",
            }
        )
    return pd.DataFrame(rows)
