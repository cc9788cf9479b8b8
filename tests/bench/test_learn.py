"""`capreq bench learn` on the smallest case: table rows, agreement of the two formulations, JSON."""

from __future__ import annotations

import json

from capreq.bench.learn import check_targets, format_table, run_bench


def test_bench_on_case_0_writes_json_and_table(tmp_path) -> None:
    out = tmp_path / "learn.json"
    result = run_bench(cases=[0], naive_cases=[0], repeats=1, memory=False, out=out)
    rows = {r["mode"]: r for r in result["rows"]}
    assert set(rows) == {"entire", "random"}
    for row in rows.values():
        assert row["max_objective_diff"] < 1e-6
        assert row["learner_rows"] < row["naive_rows"]
        assert row["speedup"] == row["naive_s"] / row["learner_s"]
    assert json.loads(out.read_text())["rows"][0]["case"] == 0
    table = format_table(result)
    assert table.startswith("| case | mode |") and "| 0 | entire | 10360 |" in table


def test_targets_report_met_and_missed() -> None:
    rows = [
        {"case": 7, "mode": "entire", "learner_s": 0.2, "speedup": 50.0},
        {"case": 7, "mode": "random", "learner_s": 0.1, "speedup": None},
    ]
    checks = check_targets({"rows": rows, "memory": {"peak_mb": 300.0}})
    assert checks["case7_entire_s"]["met"] and not checks["case7_speedup"]["met"]
    assert checks["random_s"]["met"] and checks["peak_mb"]["met"]
