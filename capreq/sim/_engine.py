"""One seeded trial: robots of the given types run the greedy strategy on a task until done or the cap."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from capreq.config import AgentTypeConfig, SimConfig, TaskConfig, TaskKind
from capreq.errors import ConfigError
from capreq.sim import _behaviours as bh
from capreq.sim._world import CoverageGrid, block_kinds, can_lift, in_view, place_blocks, start_poses
from capreq.trials import Block, TrialEvent, TrialRecord

DEFAULT_PICK_S = 10.0  # pick time of a block kind the type's pick_time_s does not list
REACH_M = 0.15  # a manipulator picks when its estimate is this close to the block
LOCALIZATION_MEMORY = 0.9  # AR(1) coefficient of the pose-estimate error (drift, then correction)
CROWD_GAP_M = 0.15  # bodies closer than their radii plus this gap slow down to pass each other
IDLE, MOVING, PICKING = 0, 1, 2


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


def _simulated_kind(task: TaskConfig, robots: list[AgentTypeConfig]) -> TaskKind:
    """The task's kind, once the fields a real rig's config may leave out are known to be set."""
    # run_sweep names every missing field before the first trial; this guards direct calls
    for robot in robots:
        if robot.speed_mps is None or robot.perception_range_m is None:
            raise ConfigError(
                f"agent_types[{robot.name}]: the simulator needs speed_mps and perception_range_m"
            )
    if task.kind is None:
        raise ConfigError(f"tasks[{task.name}].kind: the simulator needs the task's kind")
    return task.kind


class _Trial:
    """Mutable state of one running trial (arrays over robots; Python loops only where R is tiny)."""

    def __init__(
        self,
        robots: list[AgentTypeConfig],
        task: TaskConfig,
        counts: tuple[int, ...],
        seed: int,
        sim: SimConfig,
        trial: int,
    ) -> None:
        """Place blocks and robots; everything random comes from one Generator seeded by `seed`."""
        self.task, self.sim, self.counts, self.seed, self.trial = task, sim, counts, seed, trial
        self.kind = _simulated_kind(task, robots)
        self.rng = np.random.default_rng(seed)
        self.robots = robots
        n = self.n = len(robots)
        self.speed = np.array([r.speed_mps for r in robots])
        self.range = np.array([r.perception_range_m for r in robots])
        self.footprint = np.array([r.footprint_m for r in robots])
        self.speed_noise = np.array([r.speed_noise for r in robots])
        self.heading_noise = np.array([r.heading_noise_rad for r in robots])
        self.loc_noise = np.array([r.localization_noise_m for r in robots])
        self.energy_per_m = np.array([r.energy_per_m for r in robots])
        dwell = np.array([r.perception_dwell_s for r in robots])
        self.gain = np.where(dwell > 0, sim.dt_s / np.maximum(dwell, 1e-12), np.inf)
        poses = start_poses(n, sim.region_m)
        self.pos, self.yaw = poses[:, :2].copy(), poses[:, 2].copy()
        self.err = np.zeros((n, 2))
        self.distance = np.zeros(n)
        self.grid = CoverageGrid.over(sim.region_m, sim.cell_m)
        self.explores = self.kind in ("explore", "find_and_pick")
        kinds = block_kinds(self.kind, sim.n_blocks)
        hidden = self.kind == "find_and_pick"
        self.block_xy = place_blocks(
            kinds, sim, self.rng, avoid=self.pos if hidden else None, avoid_m=sim.hidden_min_dist_m
        )
        self.block_kind = kinds
        self.hidden = hidden
        nb = len(kinds)
        self.picked = np.zeros(nb, dtype=bool)
        self.picking_by = np.full(nb, -1)
        self.found = np.full(nb, not hidden)
        self.block_evidence = np.zeros(nb)
        self.knows_picked = np.zeros((n, nb), dtype=bool)
        self.knows_found = np.tile(self.found, (n, 1))
        self.lifts = np.array([[can_lift(r, k) for k in kinds] for r in robots], dtype=bool).reshape(n, nb)
        self.pick_s = np.array(
            [
                [
                    r.pick_time_s.get(k, r.pick_time_s.get("default", DEFAULT_PICK_S)) if lift else np.inf
                    for k, lift in zip(kinds, row, strict=True)
                ]
                for r, row in zip(robots, self.lifts, strict=True)
            ]
        ).reshape(n, nb)
        self.mode = np.full(n, IDLE)
        self.goal_type = np.zeros(n, dtype=int)
        self.goal_index = np.full(n, -1)
        self.goal_xy = self.pos.copy()
        self.stamp = np.zeros(n)
        self.pick_left = np.zeros(n)
        self.attempt_ok = np.zeros(n, dtype=bool)
        self.needs_plan = np.ones(n, dtype=bool)
        self.next_heartbeat = np.zeros(n)
        self.beliefs = bh.Beliefs.empty(self.pos)
        self.radio = bh.Radio(n, sim.message_delay_s, sim.message_loss, self.rng)
        self.events: list[TrialEvent] = []
        self.attempts = 0
        self.now = 0.0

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

    # ---- radio ---------------------------------------------------------------------------------
    def _broadcast(self, i: int) -> None:
        """Robot i tells its teammates its claim, its position and what it knows about the blocks."""
        est = self.pos[i] + self.err[i]
        self.radio.broadcast(
            self.now,
            i,
            int(self.goal_type[i]),
            int(self.goal_index[i]),
            (float(self.goal_xy[i, 0]), float(self.goal_xy[i, 1])),
            float(self.stamp[i]),
            (float(est[0]), float(est[1])),
            self.knows_picked[i],
            self.knows_found[i],
        )
        self.next_heartbeat[i] = self.now + self.sim.heartbeat_s

    def _deliver(self) -> None:
        """Hand out due messages; a robot whose claim clashes with an earlier one yields and replans."""
        for msg in self.radio.due(self.now):
            i = msg.receiver
            self.knows_picked[i] |= msg.picked
            self.knows_found[i] |= msg.found
            if self.mode[i] == IDLE:
                self.needs_plan[i] = True
            if not self.beliefs.hear(msg) or self.mode[i] == PICKING:
                continue
            if self.goal_type[i] == bh.BLOCK_GOAL and self.knows_picked[i, self.goal_index[i]]:
                self.needs_plan[i] = True
            elif self._clashes(i, msg) and bh.loses_conflict(self.stamp[i], i, msg.stamp, msg.sender):
                self.needs_plan[i] = True
                if msg.goal_type == bh.BLOCK_GOAL:
                    self.events.append(
                        TrialEvent(self.now, i, "yielded", f"block {msg.goal_index} to robot {msg.sender}")
                    )

    def _clashes(self, i: int, msg: bh.Message) -> bool:
        """Whether robot i's current goal is the one the message claims (or near it, for cells)."""
        if msg.goal_type != self.goal_type[i] or msg.goal_type == bh.NO_GOAL:
            return False
        if msg.goal_type == bh.BLOCK_GOAL:
            return msg.goal_index == self.goal_index[i]
        radius = bh.CLAIM_RADIUS_FACTOR * self.range[msg.sender]
        return float(np.hypot(*(self.goal_xy[i] - np.asarray(msg.goal_xy)))) < radius

    # ---- planning ------------------------------------------------------------------------------
    def _plan(self) -> None:
        """Replan robots whose goal is gone; heartbeat the others' claims."""
        for i in range(self.n):
            if self.mode[i] == PICKING:
                continue
            if self.goal_type[i] == bh.CELL_GOAL and self.grid.seen[self.goal_index[i]]:
                self.needs_plan[i] = True
            if self.needs_plan[i]:
                self.needs_plan[i] = False
                if self._choose(i):
                    self._broadcast(i)
                    continue
            if self.now >= self.next_heartbeat[i]:
                self._broadcast(i)

    def _choose(self, i: int) -> bool:
        """Pick robot i's next goal by the greedy rule; True when its claim changed."""
        old = (int(self.goal_type[i]), int(self.goal_index[i]))
        kind, index, xy = self._greedy_goal(i)
        self.goal_type[i], self.goal_index[i] = kind, index
        self.mode[i] = MOVING if kind != bh.NO_GOAL else IDLE
        if kind != bh.NO_GOAL:
            self.goal_xy[i] = xy
        if (kind, index) == old:
            return False
        self.stamp[i] = self.now
        if kind == bh.BLOCK_GOAL:
            self.events.append(
                TrialEvent(self.now, i, "claimed", f"block {index} ({self.block_kind[index]})")
            )
        return True

    def _greedy_goal(self, i: int) -> tuple[int, int, np.ndarray]:
        """A block if the team plan gives robot i one; else the nearest free frontier cell; else idle."""
        est = self.pos[i] + self.err[i]
        known = self.knows_found[i] & ~self.knows_picked[i]
        taken = self.beliefs.others_blocks(i)
        free = [b for b in np.flatnonzero(known & self.lifts[i]).tolist() if b not in taken]
        me = bh.Worker(i, self.now, est, float(self.speed[i]), self.pick_s[i])
        workers = [me, *self._teammates(i, known)]
        b = bh.plan_blocks(i, workers, self.block_xy, free) if free else -1
        if b >= 0:
            return bh.BLOCK_GOAL, b, self.block_xy[b]
        if self.explores and not (self.knows_found[i] & ~self.knows_picked[i]).any():
            claimed_xy, claimers = self.beliefs.others_cells(i)
            radius = bh.CLAIM_RADIUS_FACTOR * self.range[claimers]
            c = bh.frontier_goal(est, self.grid.centres, self.grid.seen, claimed_xy, radius)
            if c >= 0:
                return bh.CELL_GOAL, c, self.grid.centres[c]
        return bh.NO_GOAL, -1, self.pos[i]

    def _teammates(self, i: int, known: np.ndarray) -> list[bh.Worker]:
        """Robot i's view of its manipulating teammates: when and where each will next be free."""
        beliefs, out = self.beliefs, []
        for j in range(self.n):
            if j == i or not self.lifts[j].any():
                continue
            xy, free_s = beliefs.pos_xy[i, j], self.now
            c = int(beliefs.goal_index[i, j])
            if beliefs.goal_type[i, j] == bh.BLOCK_GOAL and known[c]:
                travel = float(np.hypot(*(self.block_xy[c] - xy))) / self.speed[j]
                free_s = max(self.now, beliefs.heard_s[i, j] + travel + float(self.pick_s[j, c]))
                xy = self.block_xy[c]
            out.append(bh.Worker(j, free_s, xy, float(self.speed[j]), self.pick_s[j]))
        return out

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
