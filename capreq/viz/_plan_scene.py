"""The plan as scene data (map, agents, legs, times), apart from the rerun calls that draw it."""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from capreq.errors import DataError

MISSION_TIME = "mission_time"


DEFAULT_REGION_M = 6.0  # a task's region, as in the simulator


ANIMATION_STEPS = 600


@dataclass(frozen=True)
class Leg:
    """One agent travelling from node `src` to node `dst` (indices; tasks 0..M-1, s = M, u = M+1)."""

    src: int
    dst: int
    depart_s: float
    arrive_s: float


@dataclass(frozen=True)
class AgentPlan:
    """One agent's route with its timing."""

    name: str
    agent_type: str
    legs: tuple[Leg, ...]

    @property
    def nodes(self) -> list[int]:
        """The visited nodes in order, from s to u."""
        return [self.legs[0].src, *(leg.dst for leg in self.legs)] if self.legs else []

    def position(self, xy: np.ndarray, times: np.ndarray) -> np.ndarray:
        """(len(times), 2) where the agent is: at a node while waiting/working, on the line between."""
        if not self.legs:
            return np.zeros((len(times), 2))
        stops_t, stops_xy = [], []
        for leg in self.legs:
            stops_t += [leg.depart_s, leg.arrive_s]
            stops_xy += [xy[leg.src], xy[leg.dst]]
        knots = np.asarray(stops_t, dtype=float)
        points = np.asarray(stops_xy, dtype=float)
        return np.column_stack([np.interp(times, knots, points[:, d]) for d in range(2)])


@dataclass(frozen=True)
class PlanScene:
    """Everything the plan recording shows, independent of where it came from (result or tables)."""

    node_names: list[str]  # M tasks, then "s" and "u"
    node_xy: np.ndarray  # (M+2, 2) m
    region_m: float
    agent_types: list[str]
    teams: np.ndarray  # (K, M)
    start_times: np.ndarray  # (M,) planned
    agents: list[AgentPlan]
    makespan: float
    title: str = ""
    area_m: float | None = None  # the square mission area, when the scenario names one
    executed_agents: list[AgentPlan] | None = None  # the same routes timed as the plan was executed

    @property
    def tasks(self) -> list[str]:
        """Task names (the first M nodes)."""
        return self.node_names[:-2]


def scenario_layout(scenario: Any, n_tasks: int) -> tuple[np.ndarray, float]:
    """(M+2, 2) node positions (tasks, s, u) and the task region size, from a Scenario or a mapping."""
    if isinstance(scenario, Mapping):
        source: Any = scenario
        get = source.get
    else:

        def get(key: str, default: Any = None) -> Any:
            return getattr(scenario, key, default)

    for key in ("node_xy", "locations", "positions", "node_positions"):
        value = get(key)
        if value is not None:
            xy = np.asarray(list(value.values()) if isinstance(value, Mapping) else value, dtype=float)
            break
    else:
        raise DataError("scenario has no node positions (node_xy / locations / positions)")
    if xy.shape == (n_tasks + 1, 2):  # one depot for both s and u
        xy = np.vstack([xy, xy[-1:]])
    if xy.shape != (n_tasks + 2, 2):
        raise DataError(f"scenario positions have shape {xy.shape}, expected ({n_tasks + 2}, 2)")
    region = get("region_m", None) or get("task_region_m", None) or DEFAULT_REGION_M
    return xy, float(np.atleast_1d(region)[0])


def agents_from_result(
    problem: Any,
    result: Any,
    agent_types: Sequence[str],
    executed: Mapping[int, tuple[float, float]] | None = None,
) -> list[AgentPlan]:
    """Time each route: leave s at 0, wait for the task's start, work, move on.

    Planned (executed=None): a task starts at result.start_times and each agent stays its task time.
    Executed ({task index: (start_s, finish_s)}, as capreq.experiment.execute_plan runs a plan): every
    agent of the team waits for the actual start and leaves at the actual finish.
    """
    n_tasks = problem.requirements.shape[1]
    starts = np.asarray(result.start_times, dtype=float)
    counters: dict[int, int] = {}
    agents = []
    for k, route in result.routes:
        k = int(k)
        counters[k] = counters.get(k, 0) + 1
        clock, legs = 0.0, []
        for src, dst in itertools.pairwise(route):
            arrive = clock + float(problem.travel_time[k, src, dst])
            legs.append(Leg(int(src), int(dst), clock, arrive))
            if dst < n_tasks and executed is not None and dst in executed:
                clock = max(arrive, executed[dst][1])
            elif dst < n_tasks:  # wait for the whole team, then spend the task's time there
                begin = max(arrive, starts[dst]) if np.isfinite(starts[dst]) else arrive
                clock = begin + float(problem.task_time[k, dst])
        agents.append(AgentPlan(f"{agent_types[k]} #{counters[k]}", agent_types[k], tuple(legs)))
    return agents


def executed_times(execution: pd.DataFrame, tasks: Sequence[str]) -> dict[int, tuple[float, float]]:
    """{task index: (start_s, finish_s)} from an execution table (task, start_s, finish_s, ...)."""
    missing = [c for c in ("task", "start_s", "finish_s") if c not in execution.columns]
    if missing:
        raise DataError(f"execution table: missing column(s) {missing}")
    index = {name: i for i, name in enumerate(tasks)}
    unknown = sorted(set(execution["task"]) - set(index))
    if unknown:
        raise DataError(f"execution table: unknown task(s) {unknown}")
    return {index[row.task]: (float(row.start_s), float(row.finish_s)) for row in execution.itertuples()}


def plan_scene(
    scenario: Any,
    problem: Any,
    result: Any,
    *,
    title: str = "",
    region_m: float | None = None,
    execution: pd.DataFrame | None = None,
) -> PlanScene:
    """A PlanScene from a scenario, an AllocationProblem, its AllocationResult (and its execution).

    Each agent leaves s at 0, waits at a task for its planned start, stays its task time and moves
    on; with `execution`, the same routes are also timed by the actual starts and finishes.

    Parameters
    ----------
    scenario : Scenario or mapping
        The node places: a Scenario from `build_problem`, or a mapping with "locations" (or
        "node_xy", "positions", "node_positions"): (M+2, 2) places of the tasks, s and u (or
        (M+1, 2) with one depot), and optionally "area_m" and "region_m".
    problem : AllocationProblem
        The allocation problem (its names label the scene).
    result : AllocationResult
        Its plan.
    title : str, default ""
        The scene's title.
    region_m : float, optional
        Side of a task's square region (default: the scenario's, else 6 m).
    execution : DataFrame, optional
        The execute stage's table (task, start_s, finish_s, ...).

    Returns
    -------
    PlanScene
        Node names and places, teams, start times, each agent's timed legs and the makespan.

    Raises
    ------
    DataError
        When the result has no plan, the scenario has no places or places of the wrong shape, or
        the execution table misses a column or names an unknown task.

    Examples
    --------
    Two scouts on a task 10 m north of the depot, 10 s away, staying 5 s (nodes: task, s, u):

    >>> import numpy as np
    >>> from capreq.allocate import AllocationProblem, AllocationResult
    >>> legs = np.array([[[0.0, 10.0, 10.0], [10.0, 0.0, 0.0], [10.0, 0.0, 0.0]]])
    >>> problem = AllocationProblem(
    ...     [[1.0]], [[2.0]], [3], legs, [[5.0]], legs, [100.0], agent_types=("scout",), task_names=("look",)
    ... )
    >>> result = AllocationResult(
    ...     "optimal", 65.0, 65.0, 0.0, 0.03, np.array([[2]]), [(0, [1, 0, 2]), (0, [1, 0, 2])],
    ...     np.array([10.0]), 25.0, energy=40.0,
    ... )
    >>> scene = plan_scene({"locations": [[15.0, 10.0], [15.0, 0.0]]}, problem, result, title="demo")
    >>> scene.node_names, [agent.name for agent in scene.agents]
    (['look', 's', 'u'], ['scout #1', 'scout #2'])
    >>> [(leg.depart_s, leg.arrive_s) for leg in scene.agents[0].legs]
    [(0.0, 10.0), (15.0, 25.0)]
    """
    if not getattr(result, "has_plan", True):
        raise DataError(f"the allocation has no plan to show (status {result.status})")
    n_types, n_tasks = np.asarray(result.teams).shape
    agent_types = list(problem.agent_types or [f"type_{k}" for k in range(n_types)])
    tasks = list(problem.task_names or [f"task_{i}" for i in range(n_tasks)])
    xy, region = scenario_layout(scenario, n_tasks)
    area = scenario.get("area_m") if isinstance(scenario, Mapping) else getattr(scenario, "area_m", None)
    agents = agents_from_result(problem, result, agent_types)
    executed = None
    if execution is not None and len(execution):
        executed = agents_from_result(problem, result, agent_types, executed_times(execution, tasks))
    return PlanScene(
        [*tasks, "s", "u"],
        xy,
        float(region_m or region),
        agent_types,
        np.asarray(result.teams),
        np.asarray(result.start_times, dtype=float),
        agents,
        float(result.makespan),
        title,
        None if area is None else float(area),
        executed,
    )


def lane_offsets(scene: PlanScene) -> np.ndarray:
    """(n_agents, 2) small shifts so agents on the same route are drawn side by side, not on top."""
    offsets = np.zeros((len(scene.agents), 2))
    step = 0.06 * scene.region_m
    seen: dict[tuple[int, ...], int] = {}
    for j, agent in enumerate(scene.agents):
        n = seen.get(tuple(agent.nodes), 0)
        seen[tuple(agent.nodes)] = n + 1
        lane = (n + 1) // 2 * (1 if n % 2 else -1)  # 0, +1, -1, +2, ... around the true line
        offsets[j] = lane * step * np.array([0.7071, -0.7071])
    return offsets


def team_labels(scene: PlanScene) -> list[str]:
    """Per task 'name: 2 x largebot_2, 1 x smallbot_2' (the team the plan sends)."""
    labels = []
    for i, task in enumerate(scene.tasks):
        members = [f"{int(n)} x {scene.agent_types[k]}" for k, n in enumerate(scene.teams[:, i]) if n > 0]
        labels.append(f"{task}: {', '.join(members) or 'nobody'}")
    return labels


def animation_times(scene: PlanScene, steps: int = ANIMATION_STEPS) -> np.ndarray:
    """Sample times over the mission: a regular grid plus every departure and arrival."""
    everyone = [*scene.agents, *(scene.executed_agents or [])]
    end = max([scene.makespan, *(leg.arrive_s for a in everyone for leg in a.legs), 0.0])
    knots = [t for a in everyone for leg in a.legs for t in (leg.depart_s, leg.arrive_s)]
    return np.unique(np.concatenate([np.linspace(0.0, end, steps + 1), np.asarray(knots, dtype=float)]))


def map_extent(scene: PlanScene) -> tuple[np.ndarray, np.ndarray]:
    """(lower-left, upper-right) corners framing the nodes, their task regions and the area."""
    lo = scene.node_xy.min(axis=0) - scene.region_m
    hi = scene.node_xy.max(axis=0) + scene.region_m
    if scene.area_m:
        lo, hi = np.minimum(lo, -1.0), np.maximum(hi, scene.area_m + 1.0)
    return lo, hi


def playback_speed(duration_s: float, watch_s: float = 30.0) -> float:
    """Replay speed that shows `duration_s` of mission or trial in about `watch_s` seconds."""
    return float(max(1.0, round(duration_s / watch_s)))
