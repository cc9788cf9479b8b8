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
from pydantic import BaseModel, ConfigDict, Field, model_validator

from capreq.config import RunnerConfig
from capreq.experiment import CASES, METHODS, MODES, error_markdown, evaluate, timing_markdown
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


class EvaluationConfig(BaseModel):
    """Which cases x modes x seeds x methods to evaluate and where the results go."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(default="evaluation", pattern=r"^[A-Za-z0-9_.-]+$")
    data_dir: Path = Path("data")
    cases: list[int] = Field(default_factory=lambda: [0, 1])
    modes: list[str] = Field(default_factory=lambda: ["entire", "random"])
    seeds: list[int] = Field(default_factory=lambda: [0, 1])
    methods: list[str] = Field(default_factory=lambda: ["paper"])
    pattern_errors: list[float] = Field(default_factory=lambda: [0.0])
    per_task: int = Field(default=200, ge=1)
    alpha_b: float = Field(default=1.0, gt=0)
    alpha_a: float = Field(default=0.25, ge=0)
    # One case at a time by default: the table reports fit times, and parallel fits disturb them.
    runner: RunnerConfig = Field(default_factory=lambda: RunnerConfig(kind="threads", workers=1))

    @model_validator(mode="after")
    def _known_choices(self) -> EvaluationConfig:
        """Unknown cases, modes or methods fail when the parameters are validated, before any run."""
        for field, chosen, known in (
            ("cases", self.cases, list(CASES)),
            ("modes", self.modes, list(MODES)),
            ("methods", self.methods, list(METHODS)),
        ):
            unknown = [c for c in chosen if c not in known]
            if unknown or not chosen:
                raise ValueError(f"{field}: unknown {unknown or 'empty list'}; known: {known}")
        return self

    def out_dir(self) -> Path:
        """data_dir / name."""
        return Path(self.data_dir) / self.name

    def options(self) -> dict[str, Any]:
        """Keyword arguments of capreq.experiment.evaluate, except the cases."""
        return {
            "modes": self.modes,
            "seeds": self.seeds,
            "methods": self.methods,
            "pattern_errors": self.pattern_errors,
            "per_task": self.per_task,
            "alpha_b": self.alpha_b,
            "alpha_a": self.alpha_a,
        }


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


REPORT_FILES = ("evaluation.parquet", "error_distribution.png", "timing.md")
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
    table = write_parquet(df, out / "evaluation.parquet")
    figure = error_distribution(df, out / "error_distribution.png")
    text = (
        "# Computational evaluation\n\n## Fit time (median over seeds)\n\n"
        + timing_markdown(df)
        + "\n## Prediction error\n\n"
        + error_markdown(df)
    )
    timing = write_bytes_atomic(out / "timing.md", text.encode())
    return {
        "paths": {"evaluation": str(table), "figure": str(figure), "timing": str(timing)},
        "digests": {"evaluation": artifact_digest(table)},
    }
