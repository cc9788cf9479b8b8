"""The greedy team strategy over the lossy radio: what each robot tells, hears and chooses next.

`_TeamStrategy` adds to a trial's state the radio (claims, heartbeats, yielding on a clash) and
the planning (a block by the team plan, else the nearest free frontier cell, else idle).
"""

from __future__ import annotations

import numpy as np

from capreq.sim import _behaviours as bh
from capreq.sim._state import IDLE, MOVING, PICKING, _TrialState
from capreq.trials import TrialEvent


class _TeamStrategy(_TrialState):
    """A trial's robots' radio and greedy planning, on the state of `_TrialState`."""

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
