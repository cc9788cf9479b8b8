"""The task region: coverage grid, block placement and start poses (all draws from the trial's rng)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from capreq.config import AgentTypeConfig, SimConfig, TaskKind

# Blocks of each pick task, in the order they are placed.
BLOCK_KINDS: dict[str, tuple[str, ...]] = {
    "explore": (),
    "pick_light": ("light",) * 4,
    "pick_mixed": ("light", "light", "heavy", "heavy"),
    "pick_heavy": ("heavy",) * 4,
    "find_and_pick": ("light",),
}
START_SPACING_M = 0.8  # robots enter side by side along the bottom edge
START_Y_M = 0.3


def block_kinds(kind: TaskKind, n_blocks: int) -> tuple[str, ...]:
    """Block kinds of a task; pick tasks scale the paper's four-block mix to `n_blocks`."""
    base = BLOCK_KINDS[kind]
    if kind == "explore" or kind == "find_and_pick":
        return base
    return tuple(base[i * len(base) // n_blocks] for i in range(n_blocks))


@dataclass
class CoverageGrid:
    """Square cells over the region; a cell is seen once it has been in some robot's range long enough.

    A sensor needs a cell in view for its dwell time to classify it (evidence accumulates at
    dt / dwell per robot in range), so a faster pass or a cell at the edge of the range may miss it.
    """

    centres: np.ndarray  # (N, 2)
    seen: np.ndarray  # (N,) bool
    evidence: np.ndarray  # (N,) float, seen once >= 1

    @classmethod
    def over(cls, region_m: float, cell_m: float) -> CoverageGrid:
        """A grid of ceil(region / cell)^2 cells."""
        n = max(1, int(np.ceil(region_m / cell_m - 1e-9)))
        edge = region_m / n
        axis = (np.arange(n) + 0.5) * edge
        xs, ys = np.meshgrid(axis, axis, indexing="xy")
        centres = np.column_stack([xs.ravel(), ys.ravel()])
        return cls(centres=centres, seen=np.zeros(len(centres), dtype=bool), evidence=np.zeros(len(centres)))

    def observe(self, positions: np.ndarray, ranges: np.ndarray, gains: np.ndarray) -> None:
        """Add each in-range robot's evidence gain (dt / dwell, inf for instant) to the cells."""
        in_range = in_view(self.centres, positions, ranges)
        self.evidence += (in_range * gains[:, None]).sum(axis=0)
        self.seen |= self.evidence >= 1.0 - 1e-9

    @property
    def share(self) -> float:
        """Share of the region's cells seen so far."""
        return float(self.seen.mean())


def in_view(points: np.ndarray, positions: np.ndarray, ranges: np.ndarray) -> np.ndarray:
    """(R, N) bool: which points lie within each robot's perception range (one vectorised pass)."""
    diff = points[None, :, :] - positions[:, None, :]
    d2 = np.einsum("rnk,rnk->rn", diff, diff)
    return d2 <= (ranges * ranges)[:, None]


def start_poses(n_robots: int, region_m: float) -> np.ndarray:
    """(R, 3) poses side by side, centred on the bottom edge, facing into the region."""
    offsets = (np.arange(n_robots) - (n_robots - 1) / 2) * START_SPACING_M
    xs = np.clip(region_m / 2 + offsets, 0.1, region_m - 0.1)
    return np.column_stack([xs, np.full(n_robots, START_Y_M), np.full(n_robots, np.pi / 2)])


def place_blocks(
    kinds: tuple[str, ...],
    sim: SimConfig,
    rng: np.random.Generator,
    avoid: np.ndarray | None = None,
    min_sep_m: float = 0.8,
    avoid_m: float = 0.0,
) -> np.ndarray:
    """(B, 2) block positions, apart from each other and from `avoid`.

    "uniform": anywhere in the region's inner part. "cells": the region is cut into a grid of about B
    cells and each block lands uniformly in its own randomly chosen cell (four blocks: one per
    quadrant), so placements vary but no trial has all blocks in one corner.
    """
    boxes = _placement_boxes(len(kinds), sim, rng)
    placed: list[np.ndarray] = []
    for x0, y0, x1, y1 in boxes:
        for _attempt in range(1000):
            point = rng.uniform((x0, y0), (x1, y1))
            far_from_blocks = all(np.hypot(*(point - q)) >= min_sep_m for q in placed)
            far_from_start = avoid is None or np.hypot(*(avoid - point).T).min() >= avoid_m
            if far_from_blocks and far_from_start:
                break
        placed.append(point)  # after 1000 misses keep the last draw: the region is too small to fuss
    return np.array(placed, dtype=float).reshape(len(kinds), 2)


def _placement_boxes(n: int, sim: SimConfig, rng: np.random.Generator) -> list[tuple[float, ...]]:
    """One (x0, y0, x1, y1) box per block, inside the region's margin."""
    low, high = sim.block_margin_m, sim.region_m - sim.block_margin_m
    if sim.block_layout == "uniform" or n <= 1:
        return [(low, low, high, high)] * n
    cols = int(np.ceil(np.sqrt(n)))
    rows = int(np.ceil(n / cols))
    cells = rng.permutation(rows * cols)[:n]
    width, height = (high - low) / cols, (high - low) / rows
    return [
        (
            low + (c % cols) * width,
            low + (c // cols) * height,
            low + (c % cols + 1) * width,
            low + (c // cols + 1) * height,
        )
        for c in cells
    ]


def can_lift(agent_type: AgentTypeConfig, block_kind: str) -> bool:
    """Whether an agent type's manipulator lifts blocks of `block_kind` ("heavy" lifts both kinds).

    Parameters
    ----------
    agent_type : AgentTypeConfig
        Its ``manipulation`` is "none", "light" or "heavy".
    block_kind : str
        "light" or "heavy" (any other kind counts as heavy).

    Returns
    -------
    bool

    Examples
    --------
    >>> from capreq.config import AgentTypeConfig
    >>> lifter = AgentTypeConfig(name="lifter", speed_mps=0.5, perception_range_m=1.0, manipulation="light")
    >>> can_lift(lifter, "light"), can_lift(lifter, "heavy")
    (True, False)
    """
    if block_kind == "light":
        return agent_type.manipulation in ("light", "heavy")
    return agent_type.manipulation == "heavy"
