"""A running trial's state: the robots, the blocks, the coverage grid, the beliefs and the radio.

`_TrialState` places blocks and robots from the trial's one seeded Generator; the strategy
(`_strategy.py`) and the physics and main loop (`_engine.py`) build on it.
"""

from __future__ import annotations

import numpy as np

from capreq.config import AgentTypeConfig, SimConfig, TaskConfig, TaskKind
from capreq.errors import ConfigError
from capreq.sim import _behaviours as bh
from capreq.sim._world import CoverageGrid, block_kinds, can_lift, place_blocks, start_poses
from capreq.trials import TrialEvent

DEFAULT_PICK_S = 10.0  # pick time of a block kind the type's pick_time_s does not list
IDLE, MOVING, PICKING = 0, 1, 2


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


class _TrialState:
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
