"""The greedy intra-team strategy and the lossy team radio: goals, claims, and who yields to whom."""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field

import numpy as np

NO_GOAL, CELL_GOAL, BLOCK_GOAL = 0, 1, 2
SELF_BIAS_S = 0.5  # a robot leaves a block to a teammate only if that one is this much faster
CLAIM_RADIUS_FACTOR = 1.5  # a claimed frontier cell reserves this many claimer ranges around it


@dataclass(order=True)
class Message:
    """One robot's broadcast to one teammate: its claim plus what it knows about the blocks."""

    deliver_s: float
    seq: int
    receiver: int = field(compare=False)
    sender: int = field(compare=False)
    goal_type: int = field(compare=False)
    goal_index: int = field(compare=False)
    goal_xy: tuple[float, float] = field(compare=False)
    stamp: float = field(compare=False)
    sent_s: float = field(compare=False)
    pos_xy: tuple[float, float] = field(compare=False)
    picked: np.ndarray = field(compare=False)
    found: np.ndarray = field(compare=False)


class Radio:
    """Team messages that arrive after a random delay or never (each copy independently)."""

    def __init__(self, n_robots: int, delay_s: float, loss: float, rng: np.random.Generator) -> None:
        """Empty queue for a team of `n_robots`."""
        self.n_robots, self.delay_s, self.loss, self.rng = n_robots, delay_s, loss, rng
        self.queue: list[Message] = []
        self.seq = 0
        self.sent = 0
        self.lost = 0

    def broadcast(
        self,
        now_s: float,
        sender: int,
        goal_type: int,
        goal_index: int,
        goal_xy: tuple[float, float],
        stamp: float,
        pos_xy: tuple[float, float],
        picked: np.ndarray,
        found: np.ndarray,
    ) -> None:
        """Send the sender's claim and block knowledge to every teammate."""
        if self.n_robots < 2:
            return
        draws = self.rng.random(self.n_robots)
        delays = self.rng.exponential(self.delay_s, self.n_robots) if self.delay_s > 0 else None
        picked, found = picked.copy(), found.copy()
        for receiver in range(self.n_robots):
            if receiver == sender:
                continue
            self.sent += 1
            if draws[receiver] < self.loss:
                self.lost += 1
                continue
            delay = 0.0 if delays is None else float(delays[receiver])
            self.seq += 1
            heapq.heappush(
                self.queue,
                Message(
                    now_s + delay,
                    self.seq,
                    receiver,
                    sender,
                    goal_type,
                    goal_index,
                    goal_xy,
                    stamp,
                    now_s,
                    pos_xy,
                    picked,
                    found,
                ),
            )

    def due(self, now_s: float) -> list[Message]:
        """Pop every message delivered by `now_s`, oldest first."""
        out = []
        while self.queue and self.queue[0].deliver_s <= now_s:
            out.append(heapq.heappop(self.queue))
        return out


@dataclass
class Beliefs:
    """What each robot believes about its teammates' claims (rows: believer, columns: claimer)."""

    goal_type: np.ndarray  # (R, R) int
    goal_index: np.ndarray  # (R, R) int
    goal_xy: np.ndarray  # (R, R, 2)
    stamp: np.ndarray  # (R, R)
    heard_s: np.ndarray  # (R, R) send time of the last message heard
    pos_xy: np.ndarray  # (R, R, 2) claimer's position estimate when it sent that message

    @classmethod
    def empty(cls, start_xy: np.ndarray) -> Beliefs:
        """Nobody has heard of any claim yet; everyone knows where the team started."""
        n = len(start_xy)
        return cls(
            np.zeros((n, n), dtype=int),
            np.full((n, n), -1),
            np.zeros((n, n, 2)),
            np.full((n, n), -np.inf),
            np.zeros((n, n)),
            np.tile(start_xy[None], (n, 1, 1)),
        )

    def hear(self, msg: Message) -> bool:
        """Record a claim unless a newer one from the same sender was already heard."""
        i, j = msg.receiver, msg.sender
        if msg.stamp < self.stamp[i, j]:
            return False
        self.goal_type[i, j], self.goal_index[i, j] = msg.goal_type, msg.goal_index
        self.goal_xy[i, j] = msg.goal_xy
        self.stamp[i, j] = msg.stamp
        if msg.sent_s >= self.heard_s[i, j]:
            self.heard_s[i, j], self.pos_xy[i, j] = msg.sent_s, msg.pos_xy
        return True

    def others_blocks(self, i: int) -> set[int]:
        """Blocks robot i believes its teammates have claimed."""
        mask = self.goal_type[i] == BLOCK_GOAL
        mask[i] = False
        return set(self.goal_index[i][mask].tolist())

    def others_cells(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(points (n, 2), claimers (n,)) of the frontier cells robot i believes are claimed."""
        mask = self.goal_type[i] == CELL_GOAL
        mask[i] = False
        return self.goal_xy[i][mask], np.flatnonzero(mask)


def loses_conflict(my_stamp: float, me: int, other_stamp: float, other: int) -> bool:
    """The later claim yields; equal stamps: the higher robot index yields."""
    return my_stamp > other_stamp or (my_stamp == other_stamp and me > other)


def frontier_goal(
    position: np.ndarray,
    centres: np.ndarray,
    seen: np.ndarray,
    claimed_xy: np.ndarray,
    claim_radius: np.ndarray,
) -> int:
    """Nearest unseen cell away from teammates' claimed cells (nearest unseen at all if none); -1 if done."""
    unseen = np.flatnonzero(~seen)
    if unseen.size == 0:
        return -1
    cells = centres[unseen]
    d2 = ((cells - position) ** 2).sum(axis=1)
    if len(claimed_xy):
        near = ((cells[:, None, :] - claimed_xy[None, :, :]) ** 2).sum(axis=2) < claim_radius**2
        free = ~near.any(axis=1)
        if free.any():
            d2 = np.where(free, d2, np.inf)
    return int(unseen[np.argmin(d2)])


@dataclass(frozen=True)
class Worker:
    """A robot as a block planner sees it: when and where it is next free, how fast it works."""

    robot: int
    free_s: float
    xy: np.ndarray
    speed: float
    pick_s: np.ndarray  # (B,) pick time per block, inf where it cannot lift


def plan_blocks(
    me: int,
    workers: list[Worker],
    blocks_xy: np.ndarray,
    free_blocks: list[int],
    self_bias_s: float = SELF_BIAS_S,
) -> int:
    """Greedy earliest-finish (min-min) schedule of the free blocks over the team; `me`'s first block.

    Blocks fewer teammates can lift are scheduled first (heavy before light when only some robots lift
    heavy ones), so a heavy lifter is not spent on a light block a light lifter could take.

    Every robot runs this on its own, possibly stale, beliefs and follows its own part, so a robot
    leaves a block to a teammate only when that teammate would clearly (by `self_bias_s`) finish it
    sooner: near ties make both go (a duplicate the claims sort out), never both wait.
    -1 when the plan gives `me` nothing.
    """
    free = list(free_blocks)
    state = {w.robot: (w.free_s, w.xy) for w in workers}
    by_robot = {w.robot: w for w in workers}
    lifters = {b: sum(np.isfinite(w.pick_s[b]) for w in workers) for b in free}
    while free:
        scarcest = min(lifters[b] for b in free)
        best: tuple[float, int, int] | None = None
        for robot, (free_s, xy) in state.items():
            w = by_robot[robot]
            for b in free:
                if lifters[b] != scarcest:
                    continue
                if not np.isfinite(w.pick_s[b]):
                    continue
                finish = free_s + float(np.hypot(*(blocks_xy[b] - xy))) / w.speed + float(w.pick_s[b])
                if robot == me:
                    finish -= self_bias_s
                if best is None or (finish, robot, b) < best:
                    best = (finish, robot, b)
        if best is None:
            return -1
        finish, robot, b = best
        if robot == me:
            return b
        state[robot] = (finish, blocks_xy[b])
        free.remove(b)
    return -1
