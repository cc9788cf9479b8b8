"""The experiment config's schema: pydantic models of every section, with cross-field checks."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    SerializerFunctionWrapHandler,
    field_validator,
    model_serializer,
    model_validator,
)
from pydantic_core import PydanticCustomError

from capreq.config._allocation import AllocationConfig
from capreq.config._written import WrittenSection
from capreq.errors import ConfigError

Manipulation = Literal["none", "light", "heavy"]  # "heavy" lifts light and heavy blocks
TaskKind = Literal["explore", "pick_light", "pick_mixed", "pick_heavy", "find_and_pick"]


class AgentTypeConfig(BaseModel):
    """One agent type's physical parameters (data, not code).

    `speed_mps` and `perception_range_m` are needed by the simulator (and `speed_mps` by the plan's
    travel times); a real rig's config that only imports trials and learns may leave them out.
    """

    model_config = ConfigDict(extra="forbid")

    name: str
    speed_mps: float | None = Field(default=None, gt=0)  # the simulator and the plan's travel times
    perception_range_m: float | None = Field(default=None, gt=0)  # the simulator only
    manipulation: Manipulation = "none"
    pick_time_s: dict[str, float] = Field(default_factory=dict)  # per block kind
    energy_per_m: float = Field(default=1.0, ge=0)
    perception_dwell_s: float = Field(default=0.0, ge=0)  # time a thing must stay in range to be seen
    pick_success: float = Field(default=0.9, gt=0, le=1)  # chance one pick attempt works
    footprint_m: float = Field(default=0.2, gt=0)  # body radius: robots closer than 2x slow down
    speed_noise: float = Field(default=0.1, ge=0)  # relative std of the commanded speed per step
    heading_noise_rad: float = Field(default=0.15, ge=0)  # std of the heading error per step
    localization_noise_m: float = Field(default=0.05, ge=0)  # std of the pose-estimate drift per step
    pick_time_noise: float = Field(default=0.15, ge=0)  # relative std (log-normal) of one attempt
    pick_fail_fraction: float = Field(default=0.25, gt=0, le=1)  # share of an attempt before a slip shows


class SimConfig(BaseModel):
    """How trials are run: region, clock, team messaging, and an optional external evaluator."""

    model_config = ConfigDict(extra="forbid")

    trials: int = Field(default=5, ge=1)
    region_m: float = Field(default=6.0, gt=0)
    dt_s: float = Field(default=0.5, gt=0)
    time_cap_s: float = Field(default=600.0, gt=0)
    log_traces: bool = True
    workers: int = Field(default=2, ge=1)
    cell_m: float = Field(default=0.25, gt=0)  # coverage-grid resolution
    explore_coverage: float = Field(default=0.95, gt=0, le=1)  # share of cells that counts as covered
    message_delay_s: float = Field(default=1.5, ge=0)  # mean (exponential) delay of a team message
    message_loss: float = Field(default=0.15, ge=0, lt=1)  # chance a team message is lost
    heartbeat_s: float = Field(default=4.0, gt=0)  # robots re-broadcast their claim this often
    crowd_slowdown: float = Field(default=0.5, gt=0, le=1)  # speed factor when bodies are too close
    n_blocks: int = Field(default=4, ge=1)  # blocks in the pick tasks
    block_layout: Literal["uniform", "cells"] = "cells"  # see capreq.sim._world.place_blocks
    block_margin_m: float = Field(default=0.4, ge=0)  # blocks keep this far from the region border
    hidden_min_dist_m: float = Field(default=2.0, ge=0)  # find-and-pick block: this far from the start
    pose_hz: float = Field(default=2.0, gt=0)  # poses are recorded at (at most) this rate
    # A user evaluator replacing the simulator: "module:function" (a Python callable) or
    # "cmd: <command template with {task} {team} {seed}>" that prints a completion time.
    evaluator: str | None = None
    evaluator_timeout_s: float = Field(default=60.0, gt=0)


class TaskConfig(BaseModel):
    """One task: its kind, completion-time threshold and which teams it admits.

    `kind` says what the simulator runs; a real rig's task may leave it out.
    """

    model_config = ConfigDict(extra="forbid")

    name: str
    kind: TaskKind | None = None  # the simulator only
    threshold_s: float = Field(gt=0)
    allowed_types: list[str] | None = None  # None: every agent type
    required_any: list[list[str]] = Field(default_factory=list)
    n_samples: int | None = Field(default=None, ge=1)  # None: the whole space


class SamplingConfig(BaseModel):
    """How team configurations are drawn.

    ``strategy: random`` draws each task's ``n_samples`` teams at once; ``strategy: active`` runs
    rounds instead (ask ``batch`` teams per task, simulate, label, tell; docs/active.md) until every
    team is labelled or implied, or ``max_trials`` trials have run. The active fields dump only when
    they differ from their defaults, so configs without them keep their stages' cache keys.

    Examples
    --------
    >>> SamplingConfig().model_dump()
    {'max_per_type': 4, 'max_team_size': 4}
    >>> SamplingConfig(strategy="active", max_trials=100).model_dump()["max_trials"]
    100
    """

    model_config = ConfigDict(extra="forbid")

    max_per_type: int = Field(default=4, ge=1)
    max_team_size: int | None = Field(default=4, ge=1)
    strategy: Literal["random", "active"] = "random"
    max_trials: int | None = Field(default=None, ge=1)  # active: stop once this many trials ran
    batch: int = Field(default=1, ge=1)  # active: teams per task per round

    @model_serializer(mode="wrap")
    def _dump_without_defaults(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        """The dump without the active fields at their defaults (the cache keys of older configs)."""
        dump = handler(self)
        for name in ("strategy", "max_trials", "batch"):
            if getattr(self, name) == SamplingConfig.model_fields[name].default:
                dump.pop(name, None)
        return dump


class LabelConfig(BaseModel):
    """The validity rule: P(completion <= threshold) >= min_probability."""

    model_config = ConfigDict(extra="forbid")

    rule: Literal["k_of_n", "wilson", "clopper_pearson"] = "k_of_n"
    min_probability: float = Field(default=0.8, gt=0, le=1)
    confidence: float = Field(default=0.9, gt=0, lt=1)
    # when a team's trials may stop early (capreq.trials.StoppingRule, docs/trials.md "Labels")
    sequential: Literal["none", "curtail", "sprt"] = "curtail"
    sprt_p0: float = Field(default=0.65, gt=0, lt=1)  # sprt: success rate of an invalid team
    sprt_p1: float = Field(default=0.9, gt=0, lt=1)  # sprt: success rate of a valid team
    sprt_alpha: float = Field(default=0.1, gt=0, lt=0.5)  # sprt: P(valid | p0)
    sprt_beta: float = Field(default=0.1, gt=0, lt=0.5)  # sprt: P(invalid | p1)


class NegativeOptions(WrittenSection):
    """`learning.negative_options`: keyword options of capreq.learn.fit_with_negatives.

    Used with ``learning.use_negatives``. Only the options given reach the learner (`options`); the
    others keep fit_with_negatives' defaults, which the defaults here repeat (its docstring says
    what each does). It dumps as written (`WrittenSection`): the learn stage's cache key is the one
    the options had as a free mapping.

    Examples
    --------
    >>> opts = NegativeOptions.model_validate({"margin": 0.01, "polish": "none"})
    >>> opts.options(), opts.slack_penalty
    ({'margin': 0.01, 'polish': 'none'}, 10.0)
    >>> NegativeOptions().options()
    {}
    """

    model_config = ConfigDict(extra="forbid")

    margin: float = 1e-3  # how far below b an excluded team's total falls (> tol)
    slack_penalty: float = 10.0  # cost per unit of a negative's soft-row violation
    max_rounds: int = Field(default=50, ge=0)  # assign/solve sweeps
    max_attempts: int | None = None  # capabilities tried per negative (None: all)
    gap_weight: float = Field(default=0.0, ge=0)  # weight of the gaps (< slack_penalty)
    placement: Literal["tight", "midpoint"] = "midpoint"  # capreq.learn.negatives.PLACEMENTS
    polish: Literal["milp", "none"] = "milp"  # capreq.learn.negatives.POLISHES
    milp_node_limit: int = 500
    milp_time_limit: float = 5.0  # seconds over all MILP neighbourhoods
    milp_gap: float = 1e-2
    milp_rounds: int = 3
    milp_max_binaries: int = 250
    give_up_penalty: float | None = None  # None: slack_penalty
    tol: float = 1e-7  # prediction slack when counting accepted negatives (default: the learner's)

    def options(self) -> dict[str, Any]:
        """The options given, as keyword arguments of fit_with_negatives (the others keep its defaults)."""
        given = self.model_fields_set
        return {name: getattr(self, name) for name in type(self).model_fields if name in given}


class LearnConfig(BaseModel):
    """Capabilities, their sparsity prior and the learner's weights."""

    model_config = ConfigDict(extra="forbid")

    capabilities: list[str]
    capability_mask: dict[str, list[str]]  # capability -> agent types that hold it
    requirement_mask: dict[str, list[str]]  # task -> capabilities it requires
    alpha_b: float = Field(default=1.0, gt=0)
    alpha_a: float = Field(default=0.25, ge=0)
    backend: Literal["highs", "cvxpy"] = "highs"
    use_negatives: bool = False
    # options of capreq.learn.fit_with_negatives (margin, penalties, MILP budget), see its docs
    negative_options: NegativeOptions = Field(default_factory=NegativeOptions)
    # refits of the learn stage's bootstrap (capreq.learn.ModelBootstrap); 0: none
    bootstrap: int = Field(default=0, ge=0)
    # "levels": each agent type's j-th agent adds its own non-increasing weight (docs/learning.md)
    features: Literal["counts", "levels"] = "counts"
    # learn the sparsity patterns from the labels, the masks above being a starting guess
    infer_pattern: bool = False
    # with infer_pattern: the most capabilities to learn, or "auto" (chosen by held-out error)
    n_capabilities: Literal["auto"] | Annotated[int, Field(ge=1)] | None = None

    @model_validator(mode="after")
    def _bootstrap_fits_counts(self) -> LearnConfig:
        """The bootstrap refits the configured patterns with count features only."""
        if self.bootstrap and (self.features != "counts" or self.infer_pattern):
            raise ValueError(
                "learning.bootstrap refits cumulative models on the configured patterns: set "
                "learning.bootstrap: 0 with learning.features: levels or learning.infer_pattern: true"
            )
        return self

    @model_validator(mode="after")
    def _n_capabilities_needs_inference(self) -> LearnConfig:
        """Without infer_pattern the configured capabilities are the ones learned."""
        if self.n_capabilities is not None and not self.infer_pattern:
            raise ValueError(
                "learning.n_capabilities chooses how many capabilities the pattern search keeps: "
                "set learning.infer_pattern: true, or drop n_capabilities (the capabilities list gives them)"
            )
        return self

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        """Leave the newer learning fields out of the dump at their defaults: cache keys stay."""
        dump = handler(self)
        for name in ("features", "infer_pattern", "n_capabilities"):
            if getattr(self, name) == type(self).model_fields[name].default:
                dump.pop(name, None)
        return dump


class RunnerConfig(BaseModel):
    """Which Prefect task runner executes the trials, and how they are batched.

    threads (default): one simulate task whose sweep uses `sim.workers` processes of its own;
    processes / dask: the team rows are split into coarse batches (never one Prefect task per trial),
    each batch one Prefect task on a process pool, a local Dask cluster, or the Dask scheduler at
    `address` (e.g. tcp://10.0.0.5:8786; the env var CAPREQ_DASK_ADDRESS overrides it).
    """

    model_config = ConfigDict(extra="forbid")

    kind: Literal["threads", "processes", "dask"] = "threads"
    workers: int = Field(default=2, ge=1)  # processes or local Dask workers
    address: str | None = None  # an existing Dask scheduler; None starts a local cluster
    batches_per_worker: int = Field(default=2, ge=1)  # more batches balance load, each costs ~0.2 s


class ExecutionConfig(BaseModel):
    """How often the execute stage runs the plan in the simulator (seeds seed + 1 ... seed + seeds)."""

    model_config = ConfigDict(extra="forbid")

    seeds: int = Field(default=1, ge=1)


class ExperimentConfig(BaseModel):
    """A whole experiment: agents, tasks, sampling, simulation, labels, learning, allocation.

    The validated form of one YAML config (`load_config`, `parse_config`); unknown keys are
    errors, and every agent type, task and capability a task or mask names must be defined.

    Attributes
    ----------
    experiment : str
        Name of the experiment (letters, digits, ``_ . -``, not only dots): the folder
        ``data_dir / experiment`` its artifacts live in.
    seed : int
        Base seed (>= 0) of every random draw (team samples, per-trial seeds).
    data_dir : Path
        Folder of all experiments' artifacts (default ``data``).
    agent_types : list of AgentTypeConfig
        The agent types, in the column order of every team vector.
    tasks : list of TaskConfig
        The tasks, in the column order of the requirement matrix.
    sampling : SamplingConfig
        Which teams the sample stage draws.
    sim : SimConfig
        How trials are simulated.
    labeling : LabelConfig
        The validity rule applied to each team's trials.
    learning : LearnConfig
        Capabilities, sparsity masks and learner settings.
    allocation : AllocationConfig or None
        The allocation scenario (places, fleet, weights, solver); None skips the allocate and
        execute stages.
    runner : RunnerConfig
        Which Prefect task runner executes the trials.
    execution : ExecutionConfig
        How many seeds the execute stage runs the plan under.
    agent_type_names, task_names : list of str
        The names in config order.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config(labeling={"rule": "wilson"})
    >>> config.agent_type_names, config.task("fetch").kind, config.labeling.min_probability
    (['scout', 'lifter'], 'pick_light', 0.8)
    >>> str(config.experiment_dir())
    'data/demo'
    >>> config.section_dump("seed", "sampling")
    {'seed': 0, 'sampling': {'max_per_type': 2, 'max_team_size': 4}}
    """

    model_config = ConfigDict(extra="forbid")

    experiment: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    seed: int = Field(default=0, ge=0)  # numpy's generators take no negative seed
    data_dir: Path = Path("data")
    agent_types: list[AgentTypeConfig]
    tasks: list[TaskConfig]
    sampling: SamplingConfig = Field(default_factory=SamplingConfig)
    sim: SimConfig = Field(default_factory=SimConfig)
    labeling: LabelConfig = Field(default_factory=LabelConfig)
    learning: LearnConfig
    allocation: AllocationConfig | None = None
    runner: RunnerConfig = Field(default_factory=RunnerConfig)
    execution: ExecutionConfig = Field(default_factory=ExecutionConfig)

    @field_validator("experiment")
    @classmethod
    def _plain_folder_name(cls, name: str) -> str:
        """The name is a folder inside data_dir: "." and ".." would put the artifacts elsewhere."""
        if name.strip(".") == "":
            raise PydanticCustomError(  # its own type: the message then follows the field's name
                "folder_name",
                f"{name!r} is not a folder name (the experiment's artifacts go to "
                "data_dir/<experiment>); use letters, digits, '_', '.' or '-', not only dots",
            )
        return name

    @model_validator(mode="after")
    def _names_agree(self) -> ExperimentConfig:
        """Every name a task or mask uses must be defined."""
        types = [a.name for a in self.agent_types]
        tasks = [t.name for t in self.tasks]
        caps = self.learning.capabilities
        for label, names in (("agent_types", types), ("tasks", tasks), ("learning.capabilities", caps)):
            dupes = sorted({n for n in names if names.count(n) > 1})
            if dupes:
                raise ValueError(f"{label}: duplicate name(s) {dupes}")
        for task in self.tasks:
            for name in [*(task.allowed_types or []), *(n for group in task.required_any for n in group)]:
                if name not in types:
                    raise ValueError(f"tasks[{task.name}]: unknown agent type {name!r}")
        for cap, holders in self.learning.capability_mask.items():
            if cap not in caps:
                raise ValueError(f"learning.capability_mask: unknown capability {cap!r}")
            if not holders:  # no agent type could hold it: every task requiring it is unreachable
                raise ValueError(
                    f"learning.capability_mask[{cap}]: empty; name the agent types that hold {cap}"
                )
            for name in holders:
                if name not in types:
                    raise ValueError(f"learning.capability_mask[{cap}]: unknown agent type {name!r}")
        for task_name, needs in self.learning.requirement_mask.items():
            if task_name not in tasks:
                raise ValueError(f"learning.requirement_mask: unknown task {task_name!r}")
            for cap in needs:
                if cap not in caps:
                    raise ValueError(f"learning.requirement_mask[{task_name}]: unknown capability {cap!r}")
        if self.allocation is not None:
            self.allocation.check_names(tasks, types)
        return self

    @property
    def agent_type_names(self) -> list[str]:
        """Agent-type names in config order (the column order of every team vector)."""
        return [a.name for a in self.agent_types]

    @property
    def task_names(self) -> list[str]:
        """Task names in config order."""
        return [t.name for t in self.tasks]

    def task(self, name: str) -> TaskConfig:
        """The task called `name`."""
        for task in self.tasks:
            if task.name == name:
                return task
        raise ConfigError(f"unknown task {name!r}; known: {self.task_names}")

    def experiment_dir(self) -> Path:
        """data_dir / experiment: where this experiment's artifacts live."""
        return Path(self.data_dir) / self.experiment

    def section_dump(self, *names: str) -> dict[str, Any]:
        """JSON-ready dump of some top-level sections (cache keys hash only what a stage reads)."""
        dump = self.model_dump(mode="json")
        return {name: dump[name] for name in names}
