"""Experiment configuration: pydantic models of a YAML config, with errors naming file and field.

`load_config(path)` reads and validates a config (`--set` style overrides included); the models
(`ExperimentConfig` and one per section) say what every field means and allows; `example_config()`
is a tiny valid experiment for examples and quick tries; `EvaluationConfig` holds the computational
evaluation's parameters. A real rig's config may leave out the
simulator's fields (`require_simulator_fields` names them when something must simulate), and work
too large to run is refused when the config is read (`check_sizes`).
"""

from __future__ import annotations

from capreq.config._allocation import AllocationConfig
from capreq.config._checks import (
    MAX_CANDIDATE_TEAMS,
    MAX_TRIAL_STEPS,
    MAX_TRIALS,
    PLAN_AGENT_FIELDS,
    SIMULATOR_AGENT_FIELDS,
    SIMULATOR_TASK_FIELDS,
    check_sizes,
    missing_fields,
    require_plan_fields,
    require_simulator_fields,
)
from capreq.config._evaluation import (
    EVALUATION_CASES,
    EVALUATION_METHODS,
    EVALUATION_MODES,
    EvaluationConfig,
)
from capreq.config._example import example_config
from capreq.config._load import (
    absolute_data_dir,
    apply_overrides,
    load_config,
    parse_assignments,
    parse_config,
)
from capreq.config._schema import (
    AgentTypeConfig,
    ExecutionConfig,
    ExperimentConfig,
    LabelConfig,
    LearnConfig,
    Manipulation,
    NegativeOptions,
    RunnerConfig,
    SamplingConfig,
    SimConfig,
    TaskConfig,
    TaskKind,
)
from capreq.config._written import WrittenSection

__all__ = [
    "EVALUATION_CASES",
    "EVALUATION_METHODS",
    "EVALUATION_MODES",
    "MAX_CANDIDATE_TEAMS",
    "MAX_TRIALS",
    "MAX_TRIAL_STEPS",
    "PLAN_AGENT_FIELDS",
    "SIMULATOR_AGENT_FIELDS",
    "SIMULATOR_TASK_FIELDS",
    "AgentTypeConfig",
    "AllocationConfig",
    "EvaluationConfig",
    "ExecutionConfig",
    "ExperimentConfig",
    "LabelConfig",
    "LearnConfig",
    "Manipulation",
    "NegativeOptions",
    "RunnerConfig",
    "SamplingConfig",
    "SimConfig",
    "TaskConfig",
    "TaskKind",
    "WrittenSection",
    "absolute_data_dir",
    "apply_overrides",
    "check_sizes",
    "example_config",
    "load_config",
    "missing_fields",
    "parse_assignments",
    "parse_config",
    "require_plan_fields",
    "require_simulator_fields",
]
