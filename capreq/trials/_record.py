"""What one simulated (or imported) trial produces: outcome, trajectory and events."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class TrialEvent:
    """One event on a trial's time line (claimed, picked, found, done, pick_failed, ...)."""

    time_s: float
    robot: int  # index into TrialRecord.robot_types, -1 for the team
    kind: str
    detail: str = ""


@dataclass(frozen=True)
class Block:
    """A block in the task region."""

    kind: str  # "light" | "heavy"
    x: float
    y: float
    hidden: bool = False  # True for find-and-pick: its place is unknown until perceived


@dataclass
class TrialRecord:
    """One trial of one team at one task: the outcome plus everything needed to log and replay it."""

    task: str
    kind: str
    team_counts: tuple[int, ...]  # agents per agent type, in config order
    robot_types: tuple[str, ...]  # agent-type name of each robot, len R
    trial: int
    seed: int
    completed: bool
    completion_s: float  # NaN when not completed
    region_m: tuple[float, float] = (6.0, 6.0)
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (T,) s
    poses: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))  # (T, R, [x, y, yaw])
    coverage: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (T,) share of region seen
    blocks: tuple[Block, ...] = ()
    events: tuple[TrialEvent, ...] = ()
    failure: str | None = None  # why the trial did not complete (time cap, crash, ...)
    meta: dict = field(default_factory=dict)
