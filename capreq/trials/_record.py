"""What one simulated (or imported) trial produces: outcome, trajectory and events."""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass, field

import numpy as np


@dataclass(frozen=True)
class TrialEvent:
    """One event on a trial's time line (claimed, picked, found, done, pick_failed, ...).

    Attributes
    ----------
    time_s : float
        Trial time of the event in seconds.
    robot : int
        Index into `TrialRecord.robot_types`, -1 for the team.
    kind : str
        What happened, e.g. "picked".
    detail : str, default ""
        Free text, e.g. "block 2".

    Examples
    --------
    >>> TrialEvent(12.5, 0, "picked", "block 2")
    TrialEvent(time_s=12.5, robot=0, kind='picked', detail='block 2')
    """

    time_s: float
    robot: int  # index into TrialRecord.robot_types, -1 for the team
    kind: str
    detail: str = ""


@dataclass(frozen=True)
class Block:
    """A block in the task region.

    Attributes
    ----------
    kind : str
        "light" or "heavy" (which manipulators lift it).
    x, y : float
        Position in the region, metres.
    hidden : bool, default False
        True for find-and-pick: its place is unknown until a robot perceives it.

    Examples
    --------
    >>> Block("heavy", 1.0, 2.5)
    Block(kind='heavy', x=1.0, y=2.5, hidden=False)
    """

    kind: str  # "light" | "heavy"
    x: float
    y: float
    hidden: bool = False  # True for find-and-pick: its place is unknown until perceived


@dataclass
class TrialRecord:
    """One trial of one team at one task: the outcome plus everything needed to log and replay it.

    What `capreq.sim.simulate_trial` returns and `capreq.trials.trace.read_trial_mcap` reads back;
    the fields after `completion_s` are keyword-only.

    Attributes
    ----------
    task, kind : str
        The task's name and kind (explore, pick_light, ...).
    team_counts : tuple of int
        Agents per agent type, in config order.
    robot_types : tuple of str
        The agent-type name of each of the R robots.
    trial : int
        The trial's number within its (task, team).
    seed : int
        The seed the trial ran with.
    completed : bool
        Whether the task was done within the time cap.
    completion_s : float
        Seconds until it was done; NaN when not completed.
    region_m : (float, float), default (6.0, 6.0)
        Width and height of the task region, metres.
    times : (T,) float array
        Trial time of each recorded step, seconds.
    poses : (T, R, 3) float array
        Each robot's (x, y, yaw) at each step.
    coverage : (T,) float array
        Share of the region seen at each step (may be empty).
    blocks : tuple of Block
        The blocks of the task.
    events : tuple of TrialEvent
        The trial's events in time order.
    failure : str or None
        Why the trial did not complete (time cap, crash, ...).
    meta : dict
        Further results (distances, energy, messages, pick attempts, ...).

    Examples
    --------
    >>> import numpy as np
    >>> record = TrialRecord(
    ...     "look", "explore", (1, 0), ("scout",), 0, 7, True, 1.0,
    ...     times=np.array([0.0, 1.0]), poses=np.zeros((2, 1, 3)), coverage=np.array([0.2, 0.9]),
    ... )
    >>> record.completed, record.poses.shape, record.region_m
    (True, (2, 1, 3), (6.0, 6.0))
    """

    task: str
    kind: str
    team_counts: tuple[int, ...]  # agents per agent type, in config order
    robot_types: tuple[str, ...]  # agent-type name of each robot, len R
    trial: int
    seed: int
    completed: bool
    completion_s: float  # NaN when not completed
    _: KW_ONLY  # the fields below are keyword-only
    region_m: tuple[float, float] = (6.0, 6.0)
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (T,) s
    poses: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))  # (T, R, [x, y, yaw])
    coverage: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (T,) share of region seen
    blocks: tuple[Block, ...] = ()
    events: tuple[TrialEvent, ...] = ()
    failure: str | None = None  # why the trial did not complete (time cap, crash, ...)
    meta: dict = field(default_factory=dict)
