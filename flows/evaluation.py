"""The computational evaluation flow (paper Sec. V): the oracle per case, then the joined report."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from prefect import flow
from prefect.futures import as_completed

from capreq.config import EvaluationConfig
from flows.publish import publish_evaluation
from tasks.common import configured, report_progress
from tasks.evaluation import REPORT_FILES, case_path, evaluation_report, oracle_case
from tasks.runners import make_task_runner


@flow(name="capreq-evaluation-cases")
def evaluation_cases(config: EvaluationConfig, force: bool = False) -> list[dict[str, Any]]:
    """One oracle task per case on this flow's task runner; progress as cases finish."""
    futures = [
        configured(oracle_case, config.out_dir(), force or not case_path(config, case).exists()).submit(
            config, case
        )
        for case in config.cases
    ]
    results, total = [], len(futures)
    report_progress("evaluation", 0, total)
    for future in as_completed(futures):
        results.append(future.result())
        report_progress("evaluation", len(results), total)
    return results


@flow(name="capreq-evaluation")
def capreq_evaluation(config: EvaluationConfig, force: bool = False) -> dict[str, Any]:
    """Evaluate cases x modes x seeds x methods; write evaluation.parquet, figure and timing table.

    Each case is cached on its options and the learner's code; force recomputes every case.
    """
    config = config.model_copy(update={"data_dir": Path(config.data_dir).resolve()})
    runner = make_task_runner(config.runner)
    results = evaluation_cases.with_options(task_runner=runner)(config, force)
    out = config.out_dir()
    missing = not all((out / name).exists() for name in REPORT_FILES)
    report = configured(evaluation_report, out, force or missing)(str(out), results)
    timing = Path(report["paths"]["timing"]).read_text()
    publish_evaluation(config.name, report["paths"]["evaluation"], timing)
    return report
