"""`capreq bench pattern`: learned sparsity patterns with nothing known, and the chosen number of rows.

On the paper's synthetic cases (`capreq.experiment.case_data`, 200 random teams per task for training,
each task's entire configuration space for the error) the learner starts from all-True masks
(``infer_pattern=True``, ``use_negatives=True``) twice: with the search's own number of capabilities
and with ``n_capabilities="auto"``. Per instance it records the error, the pattern F1 after matching
rows (`pattern_f1`) and per task (`projected_f1`), the pattern's size next to the identifiable part of
the truth's, the rows searched and kept, and the held-out error of each k.

`exact_smaller` flags an instance where the learned model errs on no team of the entire space with a
smaller pattern than the truth's identifiable part: there no labels, however many, could tell the two
patterns apart, so the F1 against the truth measures a choice the data do not make. To put a number
on that choice, the truth itself is consolidated on its entire space
(`capreq.learn._pattern_prune.exact_reduction`): a pattern no larger than the truth's that labels
every team of the space as the truth does (`exact_entries`, checked: `exact_errors`). Its F1 against
the truth (`exact_truth_f1`) is what a method that reports the smallest pattern fitting the labels
can reach even with every team labelled; each fit's `exact_f1` is its F1 against that pattern.

Errors, F1 and counts do not depend on the machine's load; the fit times do (kept only at a 1-minute
load below `TIMING_LOAD`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from capreq.bench._record import write_result
from capreq.experiment import case_data
from capreq.experiment._pattern_eval import _matched_f1, identifiable_pattern, pattern_f1, projected_f1
from capreq.learn import CapabilityLearner
from capreq.learn._pattern import place_thresholds, reduce_samples
from capreq.learn._pattern_prune import EXACT_MARGIN, exact_reduction
from capreq.learn._samples import predict_sparse

TIMING_LOAD = 1.5  # above this 1-minute load (2 cores) fit times are no measurement: not recorded
TARGETS = {"pattern_f1": 0.9, "fit_s": 5.0}
TUNED_SEEDS = (0, 1, 2, 3)  # seeds the consolidation and the selection were developed or checked on


def instance(case: int, seed: int, per_task: int = 200) -> dict[str, Any]:
    """Both fits of one (case, seed) with all-True masks; the record described in the module docstring."""
    truth, trains = case_data(case, seed, per_task)
    train, test = trains["random"], trains["entire"]
    guess = (np.ones_like(truth.capability_mask), np.ones_like(truth.requirement_mask))
    true_size = int(
        sum(m.sum() for m in identifiable_pattern(truth, truth.capability_mask, truth.requirement_mask))
    )
    exact_rows, exact_req = exact_reduction(*test, truth.A, truth.requirement_mask)
    exact = np.hstack(identifiable_pattern(truth, exact_rows > 0, exact_req))
    true = np.hstack(identifiable_pattern(truth, truth.capability_mask, truth.requirement_mask))
    row: dict[str, Any] = {
        "case": case,
        "seed": seed,
        "tuned": seed in TUNED_SEEDS,
        "true_entries": true_size,
        "exact_entries": int(exact.sum()),
        "exact_errors": _exact_errors(test, exact_rows, exact_req),
        "exact_truth_f1": _matched_f1(true, exact),
    }
    for label, n_capabilities in (("searched", None), ("auto", "auto")):
        learner = CapabilityLearner(
            *guess,
            infer_pattern=True,
            use_negatives=True,
            on_degenerate="report",
            n_capabilities=n_capabilities,
        ).fit(*train)
        predicted = learner.predict(test[0], test[1])
        cap, req = learner.capabilities_, learner.requirements_
        size = int(sum(m.sum() for m in identifiable_pattern(truth, cap > 0, req > 0)))
        errors = int(np.sum(predicted != test[2]))
        record: dict[str, Any] = {
            "error": errors / len(test[2]),
            "pattern_f1": pattern_f1(truth, cap, req),
            "exact_f1": _matched_f1(exact, np.hstack(identifiable_pattern(truth, cap > 0, req > 0))),
            "projected_f1": projected_f1(truth, cap, req),
            "rows": int(cap.shape[0]),
            "entries": size,
            "exact_smaller": errors == 0 and size < true_size,
            "fit_s": float(learner.fit_seconds_),
        }
        selection = learner.info_["pattern"].get("selection")
        if selection is not None:
            record["chosen"] = selection["chosen"]
            record["heldout_error"] = {str(k): v for k, v in selection.get("heldout_error", {}).items()}
        row[label] = record
    return row


def _exact_errors(test: tuple, rows: np.ndarray, requirement: np.ndarray) -> int:
    """Teams of the entire space the consolidated truth labels otherwise than the truth (0 when exact)."""
    data = reduce_samples(test[0], test[1], test[2], requirement.shape[1])
    b = place_thresholds(data, rows, requirement, EXACT_MARGIN)
    return int(np.sum(predict_sparse(rows, b, test[0], test[1], 1e-9) != test[2]))


def run_bench(
    cases: tuple[int, ...] = (0, 1, 2, 3), seeds: tuple[int, ...] = (0, 1, 2, 3), out: Path | None = None
) -> dict[str, Any]:
    """Every (case, seed); JSON to `out` when given. Returns the result."""
    rows = [instance(case, seed) for case in cases for seed in seeds]
    load = list(os.getloadavg())
    timed = load[0] < TIMING_LOAD
    result: dict[str, Any] = {
        "instances": rows,
        "summary": _summary(rows),
        "targets": TARGETS,
        "load": load,
        "fit_times_recorded": timed,
    }
    if not timed:  # the quality numbers hold at any load, the fit times do not
        for row in rows:
            for label in ("searched", "auto"):
                row[label]["fit_s"] = None
    if out is not None:
        write_result(result, out)
    return result


def _summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean error and F1 per case and per seed group (tuned on / not), for both fits."""
    out: dict[str, Any] = {}
    groups = {f"case {c}": [r for r in rows if r["case"] == c] for c in sorted({r["case"] for r in rows})}
    groups["tuned seeds"] = [r for r in rows if r["tuned"]]
    groups["other seeds"] = [r for r in rows if not r["tuned"]]
    for name, sel in groups.items():
        if not sel:
            continue
        out[name] = {
            label: {
                "mean_error_pct": round(100 * float(np.mean([r[label]["error"] for r in sel])), 3),
                "mean_pattern_f1": round(float(np.mean([r[label]["pattern_f1"] for r in sel])), 3),
                "mean_exact_f1": round(float(np.mean([r[label]["exact_f1"] for r in sel])), 3),
                "mean_projected_f1": round(float(np.mean([r[label]["projected_f1"] for r in sel])), 3),
                "exact_smaller": int(sum(r[label]["exact_smaller"] for r in sel)),
            }
            for label in ("searched", "auto")
        }
        out[name]["runs"] = len(sel)
        out[name]["mean_exact_truth_f1"] = round(float(np.mean([r["exact_truth_f1"] for r in sel])), 3)
    return out


def format_table(result: dict[str, Any]) -> str:
    """The bench as a Markdown table (errors in %)."""
    lines = [
        "| case | seed | tuned | error % | pattern F1 | F1 vs exact | exact vs truth F1 | projected F1 "
        "| rows | entries (exact, true) | auto rows | auto error % |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result["instances"]:
        s, a = r["searched"], r["auto"]
        lines.append(
            f"| {r['case']} | {r['seed']} | {'yes' if r['tuned'] else 'no'} | {100 * s['error']:.2f} | "
            f"{s['pattern_f1']:.3f} | {s['exact_f1']:.3f} | {r['exact_truth_f1']:.3f} | "
            f"{s['projected_f1']:.3f} | {s['rows']} | "
            f"{s['entries']} ({r['exact_entries']}, {r['true_entries']}) | "
            f"{a['rows']} | {100 * a['error']:.2f} |"
        )
    lines += ["", f"load {result['load'][0]:.2f}; fit times recorded: {result['fit_times_recorded']}"]
    return "\n".join(lines) + "\n"
