"""capreq bench pattern: one small instance end to end, and the summary's grouping."""

from __future__ import annotations

from capreq.bench.pattern import _summary, instance


def test_an_instance_records_both_fits_and_auto_keeps_no_more_rows():
    row = instance(0, 4, per_task=20)
    searched, auto = row["searched"], row["auto"]
    assert auto["rows"] <= searched["rows"] and auto["chosen"] == auto["rows"]
    assert 0.0 <= searched["pattern_f1"] <= 1.0 and 0.0 <= searched["error"] < 0.2
    assert searched["exact_smaller"] == (searched["error"] == 0 and searched["entries"] < row["true_entries"])
    # the truth consolidated on its space labels every team alike and is no larger than the truth
    assert row["exact_errors"] == 0 and row["exact_entries"] <= row["true_entries"]
    assert 0.0 < row["exact_truth_f1"] <= 1.0 and 0.0 <= searched["exact_f1"] <= 1.0
    assert row["tuned"] is False and set(auto["heldout_error"]) == {
        str(k) for k in range(1, len(auto["heldout_error"]) + 1)
    }


def test_summary_means_per_case_and_per_seed_group():
    def fit(error: float, f1: float) -> dict:
        return {
            "error": error,
            "pattern_f1": f1,
            "exact_f1": f1,
            "projected_f1": f1,
            "exact_smaller": error == 0,
        }

    rows = [
        {
            "case": 0,
            "seed": 0,
            "tuned": True,
            "exact_truth_f1": 0.9,
            "searched": fit(0.01, 0.8),
            "auto": fit(0.0, 0.9),
        },
        {
            "case": 0,
            "seed": 4,
            "tuned": False,
            "exact_truth_f1": 0.7,
            "searched": fit(0.03, 0.6),
            "auto": fit(0.02, 0.7),
        },
    ]
    summary = _summary(rows)
    assert summary["case 0"]["searched"]["mean_error_pct"] == 2.0
    assert summary["case 0"]["auto"]["exact_smaller"] == 1 and summary["case 0"]["runs"] == 2
    assert summary["tuned seeds"]["searched"]["mean_pattern_f1"] == 0.8
    assert summary["other seeds"]["auto"]["mean_pattern_f1"] == 0.7
    assert summary["case 0"]["mean_exact_truth_f1"] == 0.8
