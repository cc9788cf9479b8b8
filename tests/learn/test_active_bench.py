"""capreq bench active reports a censored run as a bound with its reason, never as an infinite ratio."""

from __future__ import annotations

import math

from capreq.bench import active


def test_a_censored_run_is_a_bound_not_a_ratio() -> None:
    inf = math.inf
    assert active._ratio_bounds(inf, 200.0, 150.0, 1000) == {"ratio_above": 0.75}
    assert active._ratio_bounds(40.0, inf, 40.0, 1000) == {"ratio_below": 0.04}
    assert active._ratio_bounds(40.0, 200.0, 40.0, 1000) == {}
    row = {
        "case": 7, "seed": 100, "active_per_task": inf, "random_per_task": 200.0, "ratio": None,
        "ratio_above": 0.75, "stopped": "done", "implied": 5, "implied_wrong": 0, "active_s": 1.0,
        "random_s": 1.0,
    }  # fmt: skip
    text = active._row_text(row, 250)
    assert "| >250 | 200 | >0.75 (done) |" in text and "inf" not in text


def test_the_bench_stops_a_run_the_sampler_has_finished_and_says_why(tmp_path) -> None:
    result = active.run([0], 1, batch=5, max_per_task=10, out=tmp_path / "active.json", seed_start=0)
    (row,) = result["rows"]
    # 10 teams per task is far below what 0.5 % error needs on case 0: censored at the cap
    assert row["stopped"] == "max_per_task" and row["ratio"] is None and row["active_per_task"] is None
    assert row["ratio_above"] == row["told_per_task_at_stop"] / row["random_per_task"]
    assert result["censored"] == ["case 0 seed 0: max_per_task"] and result["mean_ratio"] is None
