"""The plan in rerun: scenario map, routes, agents moving on `mission_time`, teams, and the schedule."""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from capreq.errors import DataError
from capreq.viz_style import (
    DEPOT_RGB,
    REGION_RGB,
    colors_for,
    type_colors,
)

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
    Executed ({task index: (start_s, finish_s)}, as capreq.execute runs a plan): every agent of the
    team waits for the actual start and leaves at the actual finish.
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
    title: str = "",
    region_m: float | None = None,
    execution: pd.DataFrame | None = None,
) -> PlanScene:
    """A PlanScene from a scenario, an AllocationProblem, its AllocationResult (and its execution)."""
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


def log_plan_scene(
    rec: Any, scene: PlanScene, execution: pd.DataFrame | None = None, entity_prefix: str = "plan"
) -> str:
    """Log a PlanScene (map, routes, moving agents, schedule, events); returns the prefix used."""
    import rerun as rr

    from capreq.viz_schedule import log_plan_events, log_schedule, plan_markdown  # it imports us

    prefix = entity_prefix.strip("/")
    palette = type_colors(scene.agent_types)
    n_tasks = len(scene.tasks)
    task_xy = scene.node_xy[:n_tasks]
    rec.log(f"{prefix}/map", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
    if scene.area_m:
        rec.log(
            f"{prefix}/map/area",
            rr.Boxes2D(
                mins=[0.0, 0.0],
                sizes=[scene.area_m, scene.area_m],
                colors=[(200, 200, 200)],
                labels=["mission area"],
                show_labels=False,
            ),
            static=True,
        )
    rec.log(
        f"{prefix}/map/tasks",
        rr.Boxes2D(
            centers=task_xy,
            sizes=[[scene.region_m] * 2] * n_tasks,
            colors=[REGION_RGB] * n_tasks,
            labels=list(scene.tasks),
            show_labels=False,
        ),
        static=True,
    )
    # Boxes place labels at a corner, where routes cross them; a point at the centre reads better.
    rec.log(
        f"{prefix}/map/teams",
        rr.Points2D(task_xy, radii=0.0, labels=team_labels(scene), show_labels=True),
        static=True,
    )
    depots = np.unique(scene.node_xy[n_tasks:], axis=0)
    rec.log(
        f"{prefix}/map/depot",
        rr.Points2D(depots, colors=[DEPOT_RGB], radii=0.8, labels=["depot"] * len(depots), show_labels=True),
        static=True,
    )
    lanes = lane_offsets(scene)
    for j, agent in enumerate(scene.agents):
        entity = f"{prefix}/map/routes/agent_{j}"
        # The strip holds the true node positions; a small shift per agent keeps shared legs visible.
        rec.log(entity, rr.Transform3D(translation=[*lanes[j], 0.0]), static=True)
        rec.log(
            entity,
            rr.LineStrips2D(
                [scene.node_xy[agent.nodes]],
                colors=[palette[agent.agent_type]],
                radii=0.15,
                labels=[agent.name],
                show_labels=False,
            ),
            static=True,
        )
    _log_agents(rec, scene, scene.agents, f"{prefix}/map/agents", palette)
    if scene.executed_agents:
        _log_agents(rec, scene, scene.executed_agents, f"{prefix}/map/executed_agents", palette)
    log_schedule(rec, scene, execution, f"{prefix}/schedule")
    log_plan_events(rec, scene, execution, f"{prefix}/events")
    rec.log(
        f"{prefix}/summary",
        rr.TextDocument(plan_markdown(scene, execution), media_type="text/markdown"),
        static=True,
    )
    return prefix


def log_plan(
    rec: Any,
    scenario: Any,
    problem: Any,
    result: Any,
    execution: pd.DataFrame | None = None,
    entity_prefix: str = "plan",
) -> PlanScene:
    """Log an allocation plan (see log_plan_scene); returns the scene that was logged."""
    scene = plan_scene(scenario, problem, result, execution=execution)
    log_plan_scene(rec, scene, execution, entity_prefix)
    return scene


def animation_times(scene: PlanScene, steps: int = ANIMATION_STEPS) -> np.ndarray:
    """Sample times over the mission: a regular grid plus every departure and arrival."""
    everyone = [*scene.agents, *(scene.executed_agents or [])]
    end = max([scene.makespan, *(leg.arrive_s for a in everyone for leg in a.legs), 0.0])
    knots = [t for a in everyone for leg in a.legs for t in (leg.depart_s, leg.arrive_s)]
    return np.unique(np.concatenate([np.linspace(0.0, end, steps + 1), np.asarray(knots, dtype=float)]))


def _log_agents(rec: Any, scene: PlanScene, agents: list[AgentPlan], entity: str, palette: Mapping) -> None:
    """Every agent as a point moving along its route on the mission time line."""
    import rerun as rr

    if not agents:
        return
    times = animation_times(scene)
    positions = np.stack([agent.position(scene.node_xy, times) for agent in agents], axis=1)
    rec.log(
        entity,
        rr.Points2D.from_fields(
            colors=colors_for([a.agent_type for a in agents], palette),
            radii=0.45,
            labels=[a.name for a in agents],
            show_labels=False,
        ),
        static=True,
    )
    rec.send_columns(
        entity,
        indexes=[rr.TimeColumn(MISSION_TIME, duration=times)],
        columns=rr.Points2D.columns(positions=positions.reshape(-1, 2)).partition([len(agents)] * len(times)),
    )


def map_extent(scene: PlanScene) -> tuple[np.ndarray, np.ndarray]:
    """(lower-left, upper-right) corners framing the nodes, their task regions and the area."""
    lo = scene.node_xy.min(axis=0) - scene.region_m
    hi = scene.node_xy.max(axis=0) + scene.region_m
    if scene.area_m:
        lo, hi = np.minimum(lo, -1.0), np.maximum(hi, scene.area_m + 1.0)
    return lo, hi


def plan_blueprint(scene: PlanScene, entity_prefix: str = "plan") -> Any:
    """Map with moving agents on the left; schedule, events and the summary on the right."""
    import rerun.blueprint as rrb

    prefix = entity_prefix.strip("/")
    lo, hi = map_extent(scene)
    bounds = rrb.VisualBounds2D(x_range=[lo[0], hi[0]], y_range=[-hi[1], -lo[1]])
    everything = f"+ {prefix}/map/**"
    maps = [
        rrb.Spatial2DView(
            origin=prefix,
            contents=[everything, f"- {prefix}/map/executed_agents"],
            name="as planned",
            visual_bounds=bounds,
        )
    ]
    if scene.executed_agents:
        maps.append(
            rrb.Spatial2DView(
                origin=prefix,
                contents=[everything, f"- {prefix}/map/agents"],
                name="as executed (actual task starts and finishes)",
                visual_bounds=bounds,
            )
        )
    side = rrb.Vertical(
        rrb.Spatial2DView(origin=f"{prefix}/schedule", name="schedule (s; row = task)"),
        rrb.TextLogView(origin=f"{prefix}/events", name="events"),
        rrb.TextDocumentView(origin=f"{prefix}/summary", name="plan"),
    )
    shares = [3, 2] if len(maps) == 1 else [2, 2, 2]
    return rrb.Blueprint(
        rrb.Horizontal(*maps, side, column_shares=shares),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(
            timeline=MISSION_TIME,
            play_state="playing",
            loop_mode="all",
            playback_speed=playback_speed(animation_times(scene)[-1]),
        ),
    )


def playback_speed(duration_s: float, watch_s: float = 30.0) -> float:
    """Replay speed that shows `duration_s` of mission or trial in about `watch_s` seconds."""
    return float(max(1.0, round(duration_s / watch_s)))
