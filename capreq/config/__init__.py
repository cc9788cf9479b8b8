"""Experiment configuration: pydantic models of a YAML config, with errors naming file and field.

`load_config(path)` reads and validates a config (`--set` style overrides included); the models
(`ExperimentConfig` and one per section) say what every field means and allows; `example_config()`
is a tiny valid experiment for examples and quick tries.
"""

from __future__ import annotations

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
    RunnerConfig,
    SamplingConfig,
    SimConfig,
    TaskConfig,
    TaskKind,
)

__all__ = [
    "AgentTypeConfig",
    "ExecutionConfig",
    "ExperimentConfig",
    "LabelConfig",
    "LearnConfig",
    "Manipulation",
    "RunnerConfig",
    "SamplingConfig",
    "SimConfig",
    "TaskConfig",
    "TaskKind",
    "absolute_data_dir",
    "apply_overrides",
    "example_config",
    "load_config",
    "parse_assignments",
    "parse_config",
]
