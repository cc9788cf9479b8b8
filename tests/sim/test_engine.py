"""Simulator physics: determinism, time cap, infeasible teams, and the paper's qualitative structure."""

from __future__ import annotations

import math

import numpy as np
import pytest

from capreq.config import AgentTypeConfig, SimConfig, TaskConfig
from capreq.sim._engine import simulate_trial

SMALL = AgentTypeConfig(name="small", speed_mps=0.25, perception_range_m=1.0, perception_dwell_s=6.0)
WIDE = AgentTypeConfig(name="wide", speed_mps=0.25, perception_range_m=1.5, perception_dwell_s=6.0)
FAST_PICKER = AgentTypeConfig(
    name="fast", speed_mps=0.25, perception_range_m=1.0, manipulation="light", pick_time_s={"light": 20.0}
)
SLOW_PICKER = AgentTypeConfig(
    name="slow",
    speed_mps=0.25,
    perception_range_m=1.5,
    manipulation="heavy",
    pick_time_s={"light": 45.0, "heavy": 45.0},
)
TYPES = [SMALL, WIDE, FAST_PICKER, SLOW_PICKER]
SIM = SimConfig()


def task(kind: str, threshold: float = 100.0) -> TaskConfig:
    """A task of `kind` named after it."""
    return TaskConfig(name=kind, kind=kind, threshold_s=threshold)


def times(kind: str, team: tuple[int, ...], seeds: range, sim: SimConfig = SIM) -> np.ndarray:
    """Completion times of `team` over several seeds."""
    return np.array([simulate_trial(TYPES, task(kind), team, s, sim).completion_s for s in seeds])


def test_same_seed_same_record_different_seed_differs() -> None:
    a = simulate_trial(TYPES, task("find_and_pick"), (1, 1, 1, 0), 42, SIM)
    b = simulate_trial(TYPES, task("find_and_pick"), (1, 1, 1, 0), 42, SIM)
    c = simulate_trial(TYPES, task("find_and_pick"), (1, 1, 1, 0), 43, SIM)
    assert a.completion_s == b.completion_s and a.events == b.events and a.blocks == b.blocks
    np.testing.assert_array_equal(a.poses, b.poses)
    np.testing.assert_array_equal(a.coverage, b.coverage)
    assert a.blocks != c.blocks


def test_record_shapes_and_events() -> None:
    rec = simulate_trial(TYPES, task("pick_mixed"), (0, 0, 1, 1), 3, SIM)
    assert rec.completed and rec.failure is None and rec.completion_s > 0
    assert rec.poses.shape == (len(rec.times), 2, 3) and len(rec.coverage) == len(rec.times)
    assert np.all(np.diff(rec.times) > 0) and rec.times[-1] == pytest.approx(rec.completion_s)
    kinds = [e.kind for e in rec.events]
    assert kinds.count("picked") == 4 and kinds[-1] == "done" and "claimed" in kinds
    assert rec.robot_types == ("fast", "slow") and len(rec.blocks) == 4
    # Only the heavy lifter can have picked the heavy blocks.
    heavy = {i for i, b in enumerate(rec.blocks) if b.kind == "heavy"}
    pickers = {int(e.detail.split()[1]): e.robot for e in rec.events if e.kind == "picked"}
    assert all(pickers[b] == 1 for b in heavy)


def test_time_cap_means_not_completed() -> None:
    rec = simulate_trial(TYPES, task("explore"), (1, 0, 0, 0), 0, SimConfig(time_cap_s=20.0))
    assert not rec.completed and math.isnan(rec.completion_s)
    assert "time cap" in rec.failure and rec.times[-1] <= 20.0
    assert rec.events[-1].kind == "not_completed"


@pytest.mark.parametrize(
    ("kind", "team", "why"),
    [
        ("pick_light", (2, 1, 0, 0), "light"),
        ("pick_heavy", (0, 0, 3, 0), "heavy"),
        ("find_and_pick", (1, 1, 0, 0), "light"),
    ],
)
def test_no_suitable_manipulator_is_never_completed(kind: str, team: tuple, why: str) -> None:
    rec = simulate_trial(TYPES, task(kind), team, 1, SIM)
    assert not rec.completed and math.isnan(rec.completion_s) and why in rec.failure


def test_bigger_perception_range_explores_and_finds_faster() -> None:
    seeds = range(8)
    wide_alone = np.mean(times("explore", (0, 1, 0, 0), seeds))
    assert wide_alone < 0.8 * np.mean(times("explore", (1, 0, 0, 0), seeds))
    small = times("find_and_pick", (2, 0, 1, 0), seeds)
    wide = times("find_and_pick", (0, 2, 1, 0), seeds)
    assert np.mean(wide) < np.mean(small)


def test_non_manipulators_help_find() -> None:
    seeds = range(8)
    alone = times("find_and_pick", (0, 0, 1, 0), seeds)
    helped = times("find_and_pick", (0, 2, 1, 0), seeds)
    assert np.mean(helped) < np.mean(alone)


def test_fast_picker_picks_light_blocks_faster() -> None:
    seeds = range(6)
    assert np.mean(times("pick_light", (0, 0, 1, 0), seeds)) < 0.75 * np.mean(
        times("pick_light", (0, 0, 0, 1), seeds)
    )


def test_more_robots_faster_with_diminishing_returns() -> None:
    seeds = range(6)
    one, two, four = (np.mean(times("explore", (n, 0, 0, 0), seeds)) for n in (1, 2, 4))
    assert four < two < one
    assert (two - four) < (one - two)  # the second pair of robots saves less than the second robot


def test_lossy_radio_duplicates_effort() -> None:
    """With every claim lost, robots head for the same blocks and must yield."""
    lossy = SimConfig(message_loss=0.99)
    yields = sum(
        e.kind == "yielded"
        for s in range(4)
        for e in simulate_trial(TYPES, task("pick_light"), (0, 0, 3, 0), s, lossy).events
    )
    clean = SimConfig(message_loss=0.0, message_delay_s=0.0)
    clean_yields = sum(
        e.kind == "yielded"
        for s in range(4)
        for e in simulate_trial(TYPES, task("pick_light"), (0, 0, 3, 0), s, clean).events
    )
    assert yields > clean_yields


def test_pick_failures_retry() -> None:
    clumsy = [*TYPES[:2], FAST_PICKER.model_copy(update={"pick_success": 0.3}), SLOW_PICKER]
    rec = simulate_trial(clumsy, task("pick_light"), (0, 0, 1, 0), 5, SIM)
    kinds = [e.kind for e in rec.events]
    assert rec.completed and kinds.count("picked") == 4 and kinds.count("pick_failed") >= 1


def test_bad_team_is_named() -> None:
    with pytest.raises(ValueError, match="counts"):
        simulate_trial(TYPES, task("explore"), (1, 0), 0, SIM)
    with pytest.raises(ValueError, match="one robot"):
        simulate_trial(TYPES, task("explore"), (0, 0, 0, 0), 0, SIM)
