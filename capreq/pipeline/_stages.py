"""The stages and their artifacts: what each stage reads, writes, and which config and code it depends on.

The artifacts' names and paths are `capreq.artifacts` (ARTIFACTS, artifact_path), the ground every
layer reads them from; capreq.pipeline re-exports both.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from capreq.artifacts import artifact_path
from capreq.config import SIMULATOR_AGENT_FIELDS, SIMULATOR_TASK_FIELDS, ExperimentConfig, missing_fields
from capreq.errors import ConfigError


@dataclass(frozen=True)
class StageSpec:
    """What a stage reads and writes, which config sections and library code its result depends on.

    Attributes
    ----------
    name : str
        The stage ("sample", "simulate", "label", "learn", "allocate", "execute", "visualize").
    reads, writes : tuple of str
        The artifacts (keys of capreq.artifacts.ARTIFACTS) it reads and writes.
    sections : tuple of str
        The top-level config sections in its cache key.
    code : tuple of str
        The library modules or packages whose source is in its cache key.
    needs_allocation : bool
        Skipped when the config has no `allocation` section.
    """

    name: str
    reads: tuple[str, ...]
    writes: tuple[str, ...]
    sections: tuple[str, ...]
    code: tuple[str, ...]
    needs_allocation: bool = False  # skipped when the config has no allocation section


STAGE_SPECS: tuple[StageSpec, ...] = (
    StageSpec(
        "sample",
        (),
        ("teams",),
        ("seed", "agent_types", "tasks", "sampling"),
        ("capreq.trials._sampling", "capreq.space"),
    ),
    StageSpec(
        "simulate",
        ("teams",),
        ("trials",),
        ("seed", "agent_types", "tasks", "sim", "labeling"),  # labeling: when a team stops early
        (
            "capreq.sim",
            "capreq.trials.trace",
            "capreq.trials._record",
            "capreq.trials._sequential",
            "capreq.trials._rules",
        ),
    ),
    StageSpec(
        "label",
        ("trials",),
        ("labels",),
        ("agent_types", "tasks", "labeling"),
        ("capreq.trials._labels", "capreq.trials._rules", "capreq.trials._sequential"),
    ),
    StageSpec(
        "learn",
        ("trials", "labels"),
        ("capabilities", "requirements", "model", "learn_report", "label_table", "bootstrap"),
        ("agent_types", "tasks", "labeling", "learning"),
        ("capreq.learn", "capreq.model", "capreq.status", "capreq.trials._labels", "capreq.trials._rules"),
    ),
    StageSpec(
        "allocate",
        ("model", "labels", "bootstrap"),  # labels, bootstrap: the evidence and robust team policies
        ("plan", "routes", "allocation_report"),
        ("agent_types", "tasks", "sampling", "allocation"),  # sampling: the default team-size cap
        ("capreq.allocate", "capreq.experiment._plans", "capreq.model", "capreq.status"),
        needs_allocation=True,
    ),
    StageSpec(
        "execute",
        ("model", "plan", "routes", "allocation_report"),
        ("execution", "execution_report"),
        ("seed", "agent_types", "tasks", "sampling", "sim", "allocation", "execution"),
        ("capreq.experiment._execute", "capreq.allocate", "capreq.sim"),
        needs_allocation=True,
    ),
    StageSpec(
        "visualize",
        ("trials", "labels", "model", "label_table", "plan", "routes", "allocation_report", "execution"),
        ("recordings", "report"),
        # learning: the figures' masks, and learning.bootstrap for bootstrap.png and the model view's tab
        ("experiment", "agent_types", "tasks", "learning", "allocation"),
        ("capreq.viz",),
    ),
)
STAGES: tuple[str, ...] = tuple(spec.name for spec in STAGE_SPECS)


def stage_spec(stage: str) -> StageSpec:
    """The spec of a stage, or a ConfigError listing the known stages.

    Parameters
    ----------
    stage : str
        A stage name (see STAGES).

    Returns
    -------
    StageSpec
        Its entry in STAGE_SPECS.

    Raises
    ------
    ConfigError
        When no stage has that name.

    Examples
    --------
    >>> spec = stage_spec("learn")
    >>> spec.reads, spec.sections
    (('trials', 'labels'), ('agent_types', 'tasks', 'labeling', 'learning'))
    >>> stage_spec("lern")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    capreq.errors.ConfigError: unknown stage 'lern'; stages: sample, simulate, label, learn, ...
    """
    for spec in STAGE_SPECS:
        if spec.name == stage:
            return spec
    raise ConfigError(f"unknown stage {stage!r}; stages: {', '.join(STAGES)}")


def missing_outputs(exp_dir: str | Path, stage: str) -> list[str]:
    """The artifacts a stage writes that are not on disk (deleting one must rerun the stage)."""
    return [name for name in stage_spec(stage).writes if not artifact_path(exp_dir, name).exists()]


def required_inputs(config: ExperimentConfig, stage: str) -> list[str]:
    """The artifacts `stage` reads that some stage of this config produces (others are optional)."""
    produced = {name for spec in STAGE_SPECS if not skip_reason(config, spec) for name in spec.writes}
    return [name for name in stage_spec(stage).reads if name in produced]


def skip_reason(config: ExperimentConfig, spec: StageSpec) -> str:
    """Why a run of this config skips the stage ("" when it runs)."""
    if spec.needs_allocation and config.allocation is None:
        return "no allocation section"
    if spec.name == "execute" and missing_fields(config, SIMULATOR_AGENT_FIELDS, SIMULATOR_TASK_FIELDS):
        return "no simulator fields (a rig's config)"  # executing a plan runs it in the simulator
    return ""


def producer(artifact: str) -> str:
    """The stage that writes an artifact."""
    for spec in STAGE_SPECS:
        if artifact in spec.writes:
            return spec.name
    raise KeyError(f"no stage writes {artifact!r}")


def main_artifact(exp_dir: str | Path, stage: str) -> str:
    """The artifact path shown for a stage in summaries (its first output)."""
    return str(artifact_path(exp_dir, stage_spec(stage).writes[0]))
