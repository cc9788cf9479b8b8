"""The plan in rerun: scenario map, routes, agents moving on `mission_time`, teams, and the schedule."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from capreq.viz._plan_scene import (
    MISSION_TIME,
    AgentPlan,
    PlanScene,
    animation_times,
    lane_offsets,
    map_extent,
    plan_scene,
    playback_speed,
    team_labels,
)
from capreq.viz._schedule import log_plan_events, log_schedule, plan_markdown, schedule_bounds
from capreq.viz._style import DEPOT_RGB, REGION_RGB, colors_for, type_colors


def log_plan_scene(
    rec: Any, scene: PlanScene, execution: pd.DataFrame | None = None, entity_prefix: str = "plan"
) -> str:
    """Log a PlanScene (map, routes, moving agents, schedule, events); returns the prefix used."""
    import rerun as rr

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
        rr.Points2D(task_xy, radii=0.0, labels=map_labels(scene), show_labels=True),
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


def map_labels(scene: PlanScene) -> list[str]:
    """Per task its name and one line per agent type of its team: narrow, so no label leaves the map."""
    return [label.replace(": ", ":\n").replace(", ", "\n") for label in team_labels(scene)]


def log_plan(
    rec: Any,
    scenario: Any,
    problem: Any,
    result: Any,
    execution: pd.DataFrame | None = None,
    entity_prefix: str = "plan",
) -> PlanScene:
    """Log an allocation plan (see log_plan_scene); returns the scene that was logged.

    Logs the scenario map (area, task regions with their teams, the depot), every agent's route
    and the agents moving along them on the `mission_time` timeline, the schedule against the task
    thresholds, the events and a markdown summary; with `execution`, the agents as executed too.

    Parameters
    ----------
    rec : rerun.RecordingStream
        The stream to log into (see `save_recording`).
    scenario : Scenario or mapping
        Node places (tasks, s, u) and optionally area_m and region_m (see `plan_scene`).
    problem : AllocationProblem
        The allocation problem.
    result : AllocationResult
        Its plan.
    execution : DataFrame, optional
        The execute stage's table (task, start_s, finish_s, ...).
    entity_prefix : str, default "plan"
        Where under the recording the plan goes ("plan/map", "plan/schedule", ...).

    Returns
    -------
    PlanScene
        The scene that was logged, for `plan_blueprint`.

    Raises
    ------
    DataError
        When the result has no plan, or the scenario or the execution table does not fit it.

    Examples
    --------
    Two scouts on a task 10 m north of the depot (nodes: task, s, u):

    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from capreq.allocate import AllocationProblem, AllocationResult
    >>> from capreq.viz import save_recording
    >>> legs = np.array([[[0.0, 10.0, 10.0], [10.0, 0.0, 0.0], [10.0, 0.0, 0.0]]])
    >>> problem = AllocationProblem(
    ...     [[1.0]], [[2.0]], [3], legs, [[5.0]], legs, [100.0], agent_types=("scout",), task_names=("look",)
    ... )
    >>> result = AllocationResult(
    ...     "optimal", 65.0, 65.0, 0.0, 0.03, np.array([[2]]), [(0, [1, 0, 2]), (0, [1, 0, 2])],
    ...     np.array([10.0]), 25.0, energy=40.0,
    ... )
    >>> scenario = {"locations": [[15.0, 10.0], [15.0, 0.0], [15.0, 0.0]], "area_m": 30.0}
    >>> scenes = []
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = save_recording(
    ...         Path(tmp) / "plan.rrd", lambda rec: scenes.append(log_plan(rec, scenario, problem, result))
    ...     )
    >>> [agent.name for agent in scenes[0].agents], scenes[0].makespan
    (['scout #1', 'scout #2'], 25.0)
    """
    scene = plan_scene(scenario, problem, result, execution=execution)
    log_plan_scene(rec, scene, execution, entity_prefix)
    return scene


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


def plan_blueprint(scene: PlanScene, entity_prefix: str = "plan") -> Any:
    """Map with moving agents on the left; schedule, events and the summary on the right."""
    import rerun.blueprint as rrb

    prefix = entity_prefix.strip("/")
    lo, hi = map_extent(scene)
    pad = 0.1 * float(hi[0] - lo[0])  # a label centred on a task near the edge still fits
    bounds = rrb.VisualBounds2D(x_range=[lo[0] - pad, hi[0] + pad], y_range=[-hi[1] - pad, -lo[1] + pad])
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
    sched_x, sched_y = schedule_bounds(scene)
    side = rrb.Vertical(
        rrb.Spatial2DView(
            origin=f"{prefix}/schedule",
            name="schedule (s; row = task; grey planned, green/red executed, | threshold)",
            visual_bounds=rrb.VisualBounds2D(x_range=sched_x, y_range=sched_y),
        ),
        rrb.TextLogView(origin=f"{prefix}/events", name="events"),
        rrb.TextDocumentView(origin=f"{prefix}/summary", name="plan"),
        row_shares=[2, 1, 1],  # the schedule's rows need the height for their labels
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
