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


class SimConfig(BaseModel):
    """How trials are run."""

    model_config = ConfigDict(extra="forbid")

    trials: int = Field(default=5, ge=1)
    region_m: float = Field(default=6.0, gt=0)
    dt_s: float = Field(default=0.5, gt=0)
    time_cap_s: float = Field(default=600.0, gt=0)
    log_traces: bool = True
    workers: int = Field(default=2, ge=1)
