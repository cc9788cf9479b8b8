"""The allocation scenario: depot and task places, fleet, weights; builds the AllocationProblem and tables."""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from capreq.allocate._problem import AllocationProblem, AllocationResult
from capreq.config import ExperimentConfig, require_plan_fields
from capreq.errors import ConfigError, DataError
from capreq.model import CapabilityModel

# The paper's learned model (Fu et al., Tables IV-V): A^T rows are agent types 1-5, b^T rows tasks 1-5.
PAPER_CAPABILITIES = ("P", "ML", "MH", "P2", "ML2")
PAPER_A_T = ((1, 0, 0, 1, 0), (2, 0, 0, 1, 0), (1, 0, 0, 1, 0), (1, 2, 0, 1, 1), (2, 1, 1, 1, 1))
PAPER_B_T = ((2, 0, 0, 0, 0), (0, 4, 0, 0, 0), (0, 3, 1, 0, 0), (0, 0, 3, 0, 0), (0, 0, 0, 2, 1))


class ScenarioConfig(BaseModel):
    """`allocation:` of an experiment config: where things are, the fleet, weights and solver options."""

    model_config = ConfigDict(extra="forbid")

    area_m: float = Field(default=30.0, gt=0)  # the square outdoor area (paper: 30 x 30 m)
    depot: tuple[float, float] = (15.0, 0.0)  # start s and terminal u
    task_locations: dict[str, tuple[float, float]]  # task name -> (x, y) m, every task of the config
    fleet: dict[str, int] | int = 4  # agents per type (one number: the same for every type)
    energy_weight: float = Field(default=1.0, ge=0)  # C_d
    time_weight: float = Field(default=1.0, ge=0)  # C_t
    max_team_size: int | None = Field(default=None, ge=1)  # None: sampling.max_team_size
    energy_limit: dict[str, float] | float = 300.0  # one agent's budget (per type or one number)
    energy_model: Literal["agent", "type"] = "agent"
    horizon_s: float | None = Field(default=None, gt=0)  # mission deadline; None: derived
    solver: Literal["cbc", "highs"] = "highs"
    formulation: Literal["strong", "arc", "paper"] = "strong"
    time_limit_s: float = Field(default=60.0, gt=0)
    # which teams a plan may use (capreq.allocate.TeamPolicy, docs/uncertainty.md)
    teams: Literal["nominal", "evidence", "robust"] = "nominal"
    robust_level: float = Field(default=0.05, gt=0, lt=1)  # robust: pi(y) >= 1 - robust_level

    @model_validator(mode="after")
    def _inside(self) -> ScenarioConfig:
        """Depot and tasks lie in the area; counts and limits are not negative."""
        if self.teams != "nominal" and self.formulation == "paper":
            raise ValueError(
                f"teams: {self.teams} needs formulation strong or arc (paper ignores team lists)"
            )
        for name, (x, y) in [("depot", self.depot), *self.task_locations.items()]:
            if not (0 <= x <= self.area_m and 0 <= y <= self.area_m):
                raise ValueError(f"{name} at ({x}, {y}) lies outside the {self.area_m:g} m area")
        counts = self.fleet.values() if isinstance(self.fleet, dict) else [self.fleet]
        if any(int(c) < 0 for c in counts):
            raise ValueError("fleet counts must be >= 0")
        limits = self.energy_limit.values() if isinstance(self.energy_limit, dict) else [self.energy_limit]
        if any(v < 0 for v in limits):
            raise ValueError("energy_limit must be >= 0")
        return self


@dataclass(frozen=True)
class Scenario:
    """Node names and places for maps: tasks 0..M-1, then s and u (both at the depot)."""

    node_names: tuple[str, ...]
    locations: np.ndarray  # (M+2, 2) m
    area_m: float
    agent_types: tuple[str, ...]
    distances: np.ndarray  # (M+2, M+2) m


def scenario_config(config: ExperimentConfig) -> ScenarioConfig:
    """Validate config.allocation, naming the field at fault and any unknown task or agent type.

    Parameters
    ----------
    config : ExperimentConfig
        An experiment config with an `allocation:` section.

    Returns
    -------
    ScenarioConfig
        The section with its defaults filled in (depot (15, 0) in a 30 m area, 4 agents per type,
        HiGHS, the "strong" formulation, 60 s).

    Raises
    ------
    ConfigError
        When the config has no `allocation` section, a field is invalid (a place outside the area,
        a negative count or limit), a task or agent type is unknown, or a task has no place.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config(allocation={"task_locations": {"look": [15.0, 10.0], "fetch": [15.0, 20.0]}})
    >>> scen = scenario_config(config)
    >>> scen.depot, scen.task_locations, scen.fleet, scen.solver, scen.formulation
    ((15.0, 0.0), {'look': (15.0, 10.0), 'fetch': (15.0, 20.0)}, 4, 'highs', 'strong')
    >>> scenario_config(config.model_copy(update={"allocation": {"task_locations": {"lift": [1, 1]}}}))
    Traceback (most recent call last):
    ...
    capreq.errors.ConfigError: allocation.task_locations: unknown task(s) ['lift']; known: ['fetch', 'look']
    """
    if config.allocation is None:
        raise ConfigError("the config has no `allocation` section")
    try:
        scen = ScenarioConfig.model_validate(config.allocation)
    except ValidationError as exc:
        lines = [f"allocation.{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in exc.errors()]
        raise ConfigError("\n".join(lines)) from None
    tasks, types = set(config.task_names), set(config.agent_type_names)
    for field, names, known in (
        ("task_locations", scen.task_locations, tasks),
        ("fleet", scen.fleet if isinstance(scen.fleet, dict) else {}, types),
        ("energy_limit", scen.energy_limit if isinstance(scen.energy_limit, dict) else {}, types),
    ):
        unknown = sorted(set(names) - known)
        if unknown:
            kind = "task" if field == "task_locations" else "agent type"
            raise ConfigError(f"allocation.{field}: unknown {kind}(s) {unknown}; known: {sorted(known)}")
    missing = [t for t in config.task_names if t not in scen.task_locations]
    if missing:
        raise ConfigError(f"allocation.task_locations: no place for task(s) {missing}")
    return scen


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
        When the allocation section is invalid (see `scenario_config`) or misses a type's value, or
        an agent type has no `speed_mps`.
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
        fleet=_per_type(scen.fleet, types, "fleet"),
        travel_time=dist[None] / speed[:, None, None],
        task_time=np.repeat(threshold[None], len(types), 0),
        travel_energy=dist[None] * per_m[:, None, None],
        energy_limit=_per_type(scen.energy_limit, types, "energy_limit"),
        energy_weight=scen.energy_weight,
        time_weight=scen.time_weight,
        max_team_size=cap,
        horizon_s=scen.horizon_s,
        energy_model=scen.energy_model,
        agent_types=tuple(types),
        task_names=tuple(tasks),
        capability_names=tuple(model.capabilities),
        tol=model.tol,
    )
    names = (*tasks, "s", "u")
    return problem, Scenario(names, places, scen.area_m, tuple(types), dist)


def _per_type(value: dict[str, Any] | float, types: list[str], field: str) -> np.ndarray:
    """A per-type array from one number or a name -> value mapping covering every type."""
    if not isinstance(value, dict):
        return np.full(len(types), value)
    missing = [t for t in types if t not in value]
    if missing:
        raise ConfigError(f"allocation.{field}: no value for agent type(s) {missing}")
    return np.array([value[t] for t in types])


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
