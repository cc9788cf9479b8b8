"""One seeded trial: robots of the given types run the greedy strategy on a task until done or the cap.

This module holds the entry point, the main loop, the physics (motion, perception, picking) and
the packing of the result; the trial's state is in `_state.py`, the team's strategy in `_strategy.py`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from capreq.config import AgentTypeConfig, SimConfig, TaskConfig
from capreq.sim import _behaviours as bh
from capreq.sim._state import DEFAULT_PICK_S, IDLE, MOVING, PICKING
from capreq.sim._strategy import _TeamStrategy
from capreq.sim._world import in_view
from capreq.trials import Block, TrialEvent, TrialRecord

REACH_M = 0.15  # a manipulator picks when its estimate is this close to the block
LOCALIZATION_MEMORY = 0.9  # AR(1) coefficient of the pose-estimate error (drift, then correction)
CROWD_GAP_M = 0.15  # bodies closer than their radii plus this gap slow down to pass each other


def simulate_trial(
    agent_types: list[AgentTypeConfig],
    task: TaskConfig,
    team_counts: Sequence[int],
    seed: int,
    sim: SimConfig,
    trial: int = 0,
) -> TrialRecord:
    """Run one trial of `team_counts` (agents per type, config order) at `task`; seeded, deterministic.

    The robots start side by side on the region's bottom edge and follow the greedy team strategy
    over the lossy team radio until the task is done (explore: the coverage share reached; pick
    tasks: every block picked), impossible (a block no robot lifts) or the time cap is hit.

    Parameters
    ----------
    agent_types : list of AgentTypeConfig
        Every agent type, in config order.
    task : TaskConfig
        The task (its kind sets the blocks and the goal).
    team_counts : sequence of int
        Agents per type (>= 0, at least one robot).
    seed : int
        Seeds the trial's one random generator (see `trial_seed`).
    sim : SimConfig
        Region, clock, time cap, noise and radio settings.
    trial : int, default 0
        The trial's number, stored in the record.

    Returns
    -------
    TrialRecord
        The outcome, the (subsampled) trajectory, the blocks, the events and meta (distances,
        energy, messages, pick attempts, blocks picked, final coverage).

    Raises
    ------
    ValueError
        When `team_counts` has the wrong length, a negative count, or no robot.

    Examples
    --------
    >>> from capreq.config import AgentTypeConfig, SimConfig, TaskConfig
    >>> scout = AgentTypeConfig(name="scout", speed_mps=1.0, perception_range_m=1.5)
    >>> lifter = AgentTypeConfig(
    ...     name="lifter", speed_mps=0.5, perception_range_m=1.0, manipulation="light",
    ...     pick_time_s={"light": 4.0},
    ... )
    >>> fetch = TaskConfig(name="fetch", kind="pick_light", threshold_s=90)
    >>> sim = SimConfig(region_m=3.0, n_blocks=2)
    >>> record = simulate_trial([scout, lifter], fetch, [1, 1], seed=7, sim=sim)
    >>> record.completed, record.completion_s, [event.kind for event in record.events]
    (True, 13.5, ['claimed', 'picked', 'claimed', 'picked', 'done'])
    >>> simulate_trial([scout, lifter], fetch, [1, 1], seed=7, sim=sim).completion_s  # same seed
    13.5
    >>> simulate_trial([scout, lifter], fetch, [1, 0], seed=7, sim=sim).failure
    'no robot in the team can lift a light block'
    """
    if len(team_counts) != len(agent_types):
        raise ValueError(f"team has {len(team_counts)} counts for {len(agent_types)} agent types")
    if any(int(c) < 0 for c in team_counts) or sum(int(c) for c in team_counts) == 0:
        raise ValueError(f"team {tuple(team_counts)} must have non-negative counts and one robot")
    robots = [a for a, n in zip(agent_types, team_counts, strict=True) for _ in range(int(n))]
    return _Trial(robots, task, tuple(int(c) for c in team_counts), seed, sim, trial).run()


class _Trial(_TeamStrategy):
    """One running trial: the main loop, the physics and the result, on the state and strategy."""

    # ---- the main loop -------------------------------------------------------------------------
    def run(self) -> TrialRecord:
        """Step until the task is done, impossible, or the time cap is hit."""
        sim = self.sim
        stride = max(1, round(1.0 / (sim.pose_hz * sim.dt_s)))
        times: list[float] = []
        poses: list[np.ndarray] = []
        coverage: list[float] = []
        self._observe()
        failure = self._impossible()
        completion = np.nan
        steps = int(np.ceil(sim.time_cap_s / sim.dt_s - 1e-9))
        step = 0
        self._record(times, poses, coverage)
        while failure is None and step < steps:
            self._deliver()
            self._plan()
            self._move()
            self._observe()
            self._pick()
            step += 1
            self.now = step * sim.dt_s
            done = self._done()
            if done or step % stride == 0:
                self._record(times, poses, coverage)
            if done:
                completion = self.now
                self.events.append(TrialEvent(self.now, -1, "done", self.kind))
                break
        else:
            if failure is None:
                failure = f"time cap {sim.time_cap_s:g} s reached ({self._progress()})"
        if failure is not None:
            self.events.append(TrialEvent(self.now, -1, "not_completed", failure))
        return self._result(completion, failure, times, poses, coverage)

    def _record(self, times: list[float], poses: list[np.ndarray], coverage: list[float]) -> None:
        """Append the current poses and coverage to the (subsampled) trajectory."""
        times.append(self.now)
        poses.append(np.column_stack([self.pos, self.yaw]))
        coverage.append(self.grid.share)

    def _impossible(self) -> str | None:
        """Why no strategy can finish (a block nobody in the team lifts), else None."""
        for b, kind in enumerate(self.block_kind):
            if not self.lifts[:, b].any():
                return f"no robot in the team can lift a {kind} block"
        return None

    def _done(self) -> bool:
        """Explore: coverage reached; pick tasks: every block picked."""
        if self.task.kind == "explore":
            return self.grid.share >= self.sim.explore_coverage
        return bool(self.picked.all())

    def _progress(self) -> str:
        """How far the team got, for the failure reason."""
        if self.task.kind == "explore":
            return f"coverage {self.grid.share:.0%}"
        return f"{int(self.picked.sum())} of {len(self.picked)} blocks picked"

    # ---- physics -------------------------------------------------------------------------------
    def _move(self) -> None:
        """Drive moving robots toward their goals with speed/heading noise, crowding and pose drift."""
        dt = self.sim.dt_s
        noise = self.rng.standard_normal((self.n, 4))
        moving = self.mode == MOVING
        to_goal = self.goal_xy - (self.pos + self.err)
        dist = np.hypot(to_goal[:, 0], to_goal[:, 1])
        heading = np.arctan2(to_goal[:, 1], to_goal[:, 0]) + self.heading_noise * noise[:, 0]
        speed = self.speed * np.clip(1.0 + self.speed_noise * noise[:, 1], 0.2, 2.0)
        speed = speed * self._crowding()
        step = np.where(moving, np.minimum(speed * dt, dist), 0.0)
        self.pos += step[:, None] * np.column_stack([np.cos(heading), np.sin(heading)])
        np.clip(self.pos, 0.0, self.sim.region_m, out=self.pos)
        self.yaw = np.where(moving & (step > 0), heading, self.yaw)
        self.distance += step
        self.err = LOCALIZATION_MEMORY * self.err + self.loc_noise[:, None] * noise[:, 2:4]

    def _crowding(self) -> np.ndarray:
        """Speed factor per robot: robots whose bodies nearly touch slow down to pass each other."""
        if self.n < 2:
            return np.ones(1)
        diff = self.pos[:, None, :] - self.pos[None, :, :]
        d = np.hypot(diff[..., 0], diff[..., 1])
        np.fill_diagonal(d, np.inf)
        close = (d < self.footprint[:, None] + self.footprint[None, :] + CROWD_GAP_M).any(axis=1)
        return np.where(close, self.sim.crowd_slowdown, 1.0)

    def _observe(self) -> None:
        """Update coverage; robots find hidden blocks in range and notice goal blocks already taken."""
        if self.explores:
            self.grid.observe(self.pos, self.range, np.where(np.isinf(self.gain), 2.0, self.gain))
        if self.hidden and not self.found.all():
            view = in_view(self.block_xy, self.pos, self.range)  # (R, B)
            self.block_evidence += (view * np.where(np.isinf(self.gain), 2.0, self.gain)[:, None]).sum(0)
            for b in np.flatnonzero(~self.found & (self.block_evidence >= 1.0 - 1e-9)):
                d = np.hypot(*(self.pos - self.block_xy[b]).T)
                finders = np.flatnonzero(view[:, b])
                if finders.size:
                    finder = int(finders[np.argmin(d[finders])])
                    self.found[b] = True
                    self.knows_found[finders, b] = True
                    self.needs_plan[finders] = True
                    self.events.append(TrialEvent(self.now, finder, "found", f"block {b}"))
                    self._broadcast(finder)
        for i in np.flatnonzero((self.goal_type == bh.BLOCK_GOAL) & (self.mode == MOVING)):
            b = self.goal_index[i]
            holder = self.picking_by[b]
            if (self.picked[b] or holder not in (-1, i)) and np.hypot(
                *(self.pos[i] - self.block_xy[b])
            ) <= self.range[i]:
                self.knows_picked[i, b] |= self.picked[b]
                if holder >= 0:  # it sees a teammate at work on its block
                    self.beliefs.goal_type[i, holder], self.beliefs.goal_index[i, holder] = bh.BLOCK_GOAL, b
                self.needs_plan[i] = True
                self.events.append(TrialEvent(self.now, int(i), "yielded", f"block {b} already taken"))

    def _pick(self) -> None:
        """Start picks on arrival; finish attempts, which fail (and are retried) at random."""
        dt = self.sim.dt_s
        for i in range(self.n):
            if self.goal_type[i] != bh.BLOCK_GOAL:
                continue
            b = int(self.goal_index[i])
            robot = self.robots[i]
            if self.mode[i] == MOVING:
                est_dist = np.hypot(*(self.block_xy[b] - self.pos[i] - self.err[i]))
                if est_dist <= REACH_M and not self.picked[b] and self.picking_by[b] in (-1, i):
                    self.mode[i], self.picking_by[b] = PICKING, i
                    self.pick_left[i] = self._attempt_time(robot, self.block_kind[b], i)
            elif self.mode[i] == PICKING:
                self.pick_left[i] -= dt
                if self.pick_left[i] > 1e-9:
                    continue
                if self.attempt_ok[i]:
                    self.picked[b] = True
                    self.knows_picked[i, b] = True
                    self.picking_by[b] = -1
                    self.mode[i], self.goal_type[i], self.goal_index[i] = IDLE, bh.NO_GOAL, -1
                    self.needs_plan[i] = True
                    self.events.append(TrialEvent(self.now + dt, i, "picked", f"block {b}"))
                    self._broadcast(i)
                else:
                    self.events.append(TrialEvent(self.now + dt, i, "pick_failed", f"block {b}"))
                    self.pick_left[i] = self._attempt_time(robot, self.block_kind[b], i)

    def _attempt_time(self, robot: AgentTypeConfig, kind: str, i: int) -> float:
        """Start one pick attempt of robot i: whether it works, and how long until that is known.

        The type's pick time with log-normal noise; a failing grasp is noticed after
        `pick_fail_fraction` of it, then the robot tries again.
        """
        self.attempts += 1
        base = robot.pick_time_s.get(kind, robot.pick_time_s.get("default", DEFAULT_PICK_S))
        self.attempt_ok[i] = bool(self.rng.random() < robot.pick_success)
        share = 1.0 if self.attempt_ok[i] else robot.pick_fail_fraction
        return float(share * base * np.exp(robot.pick_time_noise * self.rng.standard_normal()))

    def _result(
        self,
        completion: float,
        failure: str | None,
        times: list[float],
        poses: list[np.ndarray],
        coverage: list[float],
    ) -> TrialRecord:
        """Pack the outcome and the trajectory into a TrialRecord."""
        blocks = tuple(
            Block(kind=k, x=float(x), y=float(y), hidden=self.hidden)
            for k, (x, y) in zip(self.block_kind, self.block_xy, strict=True)
        )
        meta = {
            "distance_m": self.distance.round(3).tolist(),
            "energy": (self.distance * self.energy_per_m).round(3).tolist(),
            "messages_sent": self.radio.sent,
            "messages_lost": self.radio.lost,
            "pick_attempts": self.attempts,
            "blocks_picked": int(self.picked.sum()),
            "final_coverage": round(self.grid.share, 4),
        }
        return TrialRecord(
            task=self.task.name,
            kind=self.kind,
            team_counts=self.counts,
            robot_types=tuple(r.name for r in self.robots),
            trial=self.trial,
            seed=self.seed,
            completed=failure is None,
            completion_s=float(completion) if failure is None else float("nan"),
            region_m=(self.sim.region_m, self.sim.region_m),
            times=np.asarray(times, dtype=float),
            poses=np.asarray(poses, dtype=float).reshape(len(times), self.n, 3),
            coverage=np.asarray(coverage, dtype=float),
            blocks=blocks,
            events=tuple(sorted(self.events, key=lambda e: e.time_s)),
            failure=failure,
            meta=meta,
        )
