"""Simulator configuration: agent-type physics and trial settings (validated pydantic models)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

Manipulation = Literal["none", "light", "heavy"]  # "heavy" lifts light and heavy blocks
TaskKind = Literal["explore", "pick_light", "pick_mixed", "pick_heavy", "find_and_pick"]


class AgentTypeConfig(BaseModel):
    """One agent type's physical parameters (data, not code)."""

    model_config = ConfigDict(extra="forbid")

    name: str
    speed_mps: float = Field(gt=0)
    perception_range_m: float = Field(gt=0)
    manipulation: Manipulation = "none"
    pick_time_s: dict[str, float] = Field(default_factory=dict)  # per block kind
    energy_per_m: float = Field(default=1.0, ge=0)
    perception_dwell_s: float = Field(default=0.0, ge=0)  # time a thing must stay in range to be seen
    pick_success: float = Field(default=0.9, gt=0, le=1)  # chance one pick attempt works
    footprint_m: float = Field(default=0.2, gt=0)  # body radius: robots closer than 2x slow down
    speed_noise: float = Field(default=0.1, ge=0)  # relative std of the commanded speed per step
    heading_noise_rad: float = Field(default=0.15, ge=0)  # std of the heading error per step
    localization_noise_m: float = Field(default=0.05, ge=0)  # std of the pose-estimate drift per step
    pick_time_noise: float = Field(default=0.15, ge=0)  # relative std (log-normal) of one attempt
    pick_fail_fraction: float = Field(default=0.25, gt=0, le=1)  # share of an attempt before a slip shows

    def can_lift(self, block_kind: str) -> bool:
        """Whether this type's manipulator lifts blocks of `block_kind`."""
        if block_kind == "light":
            return self.manipulation in ("light", "heavy")
        return self.manipulation == "heavy"


class SimConfig(BaseModel):
    """How trials are run: region, clock, team messaging, and an optional external evaluator."""

    model_config = ConfigDict(extra="forbid")

    trials: int = Field(default=5, ge=1)
    region_m: float = Field(default=6.0, gt=0)
    dt_s: float = Field(default=0.5, gt=0)
    time_cap_s: float = Field(default=600.0, gt=0)
    log_traces: bool = True
    workers: int = Field(default=2, ge=1)
    cell_m: float = Field(default=0.25, gt=0)  # coverage-grid resolution
    explore_coverage: float = Field(default=0.95, gt=0, le=1)  # share of cells that counts as covered
    message_delay_s: float = Field(default=1.5, ge=0)  # mean (exponential) delay of a team message
    message_loss: float = Field(default=0.15, ge=0, lt=1)  # chance a team message is lost
    heartbeat_s: float = Field(default=4.0, gt=0)  # robots re-broadcast their claim this often
    crowd_slowdown: float = Field(default=0.5, gt=0, le=1)  # speed factor when bodies are too close
    n_blocks: int = Field(default=4, ge=1)  # blocks in the pick tasks
    block_layout: Literal["uniform", "cells"] = "cells"  # see capreq.sim.world.place_blocks
    block_margin_m: float = Field(default=0.4, ge=0)  # blocks keep this far from the region border
    hidden_min_dist_m: float = Field(default=2.0, ge=0)  # find-and-pick block: this far from the start
    pose_hz: float = Field(default=2.0, gt=0)  # poses are recorded at (at most) this rate
    # A user evaluator replacing the simulator: "module:function" (a Python callable) or
    # "cmd: <command template with {task} {team} {seed}>" that prints a completion time.
    evaluator: str | None = None
    evaluator_timeout_s: float = Field(default=60.0, gt=0)
