"""The computational evaluation as Prefect tasks: the synthetic oracle per case, then the report.

The ground-truth oracle (paper eq. 13) stands in for simulate + label: each case task draws the truth
of every seed, trains on the entire space or a random subset and scores on the entire space
(capreq.experiment.evaluate). Each case is one cached task writing cases/case_<k>.parquet; the report
task joins them into evaluation.parquet, the error figure and the timing table.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
from prefect import task
from prefect.cache_policies import INPUTS, TASK_SOURCE, CachePolicy
from prefect.context import TaskRunContext
from prefect.utilities.hashing import hash_objects

from capreq.artifacts import EVALUATION_FILES
from capreq.config import EvaluationConfig
from capreq.experiment import error_markdown, evaluate, timing_markdown
from capreq.io import read_parquet, write_bytes_atomic, write_parquet
from capreq.pipeline import artifact_digest, code_digest
from capreq.viz import error_distribution
from tasks.common import log

EVAL_CODE = (
    "capreq.experiment._evaluate",
    "capreq.experiment._synthetic",
    "capreq.learn",
    "capreq.model",
    "capreq.space",
    "capreq.status",
)


@dataclass
class EvaluationKey(CachePolicy):
    """Cache-key part from the evaluation options (not the case list or the runner) and the code."""

    def compute_key(
        self, task_ctx: TaskRunContext, inputs: dict[str, Any], flow_parameters: dict[str, Any], **kwargs: Any
    ) -> str | None:
        """Hash evaluate()'s options and the learner's source."""
        config = (inputs or {}).get("config")
        if config is None:
            return None
        if not isinstance(config, EvaluationConfig):
            config = EvaluationConfig.model_validate(config)
        return hash_objects(
            {"options": config.options(), "code": code_digest(EVAL_CODE)}, raise_on_failure=True
        )


REPORT_FILES = tuple(EVALUATION_FILES[name] for name in ("table", "figure", "timing"))
EVAL_POLICY = EvaluationKey() + (INPUTS - "config") + TASK_SOURCE


def case_path(config: EvaluationConfig, case: int) -> Path:
    """Where one case's rows are stored."""
    return config.out_dir() / "cases" / f"case_{case}.parquet"


@task(name="oracle-case", cache_policy=EVAL_POLICY, persist_result=True)
def oracle_case(config: EvaluationConfig, case: int) -> dict[str, Any]:
    """Evaluate one case on the ground-truth oracle for every seed, mode and method; write its rows."""
    df = evaluate(cases=[case], **config.options())
    path = write_parquet(df, case_path(config, case))
    log(f"case {case}: {len(df)} rows, mean error {100 * df['error'].mean():.2f}%")
    return {"case": case, "path": str(path), "digest": artifact_digest(path)}


@task(name="evaluation-report", cache_policy=INPUTS + TASK_SOURCE, persist_result=True)
def evaluation_report(out_dir: str, case_results: list[dict[str, Any]]) -> dict[str, Any]:
    """Join the case tables into evaluation.parquet; write the error figure and the timing markdown."""
    out = Path(out_dir)
    df = pd.concat(
        [read_parquet(r["path"]) for r in sorted(case_results, key=lambda r: r["case"])], ignore_index=True
    )
    table = write_parquet(df, out / EVALUATION_FILES["table"])
    figure = error_distribution(df, out / EVALUATION_FILES["figure"])
    text = (
        "# Computational evaluation\n\n## Fit time (median over seeds)\n\n"
        + timing_markdown(df)
        + "\n## Prediction error\n\n"
        + error_markdown(df)
    )
    timing = write_bytes_atomic(out / EVALUATION_FILES["timing"], text.encode())
    return {
        "paths": {"evaluation": str(table), "figure": str(figure), "timing": str(timing)},
        "digests": {"evaluation": artifact_digest(table)},
    }
