"""The computational evaluation's parameters: which cases x modes x seeds x methods, and where to."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from capreq.config._schema import RunnerConfig

# The choices the evaluation knows (capreq.experiment: CASES, MODES, METHODS are keyed by these).
EVALUATION_CASES = (0, 1, 2, 3, 4, 5, 6, 7)  # the paper's test cases 0-7
EVALUATION_MODES = ("entire", "random")  # train on the entire space, or on `per_task` random teams
EVALUATION_METHODS = ("paper", "negatives", "naive")  # the LP, learning from invalid teams too, cvxpy


class EvaluationConfig(BaseModel):
    """Which cases x modes x seeds x methods to evaluate and where the results go.

    The parameters of the evaluation flow (`flows.evaluation`); `options()` are the keyword
    arguments of capreq.experiment.evaluate. Unknown cases, modes or methods are refused when the
    parameters are validated, before any run.

    Examples
    --------
    >>> config = EvaluationConfig(cases=[3], seeds=[4])
    >>> str(config.out_dir()), config.options()["seeds"], config.runner.workers
    ('data/evaluation', [4], 1)
    >>> EvaluationConfig(methods=["magic"])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    pydantic_core._pydantic_core.ValidationError: 1 validation error for EvaluationConfig
      Value error, methods: unknown ['magic']; known: ['paper', 'negatives', 'naive'] ...
    """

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
            ("cases", self.cases, list(EVALUATION_CASES)),
            ("modes", self.modes, list(EVALUATION_MODES)),
            ("methods", self.methods, list(EVALUATION_METHODS)),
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
