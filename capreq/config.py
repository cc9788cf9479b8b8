"""Experiment configuration: pydantic models of a YAML config, with errors naming file and field."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from capreq.errors import ConfigError

Manipulation = Literal["none", "light", "heavy"]  # "heavy" lifts light and heavy blocks
TaskKind = Literal["explore", "pick_light", "pick_mixed", "pick_heavy", "find_and_pick"]


class AgentTypeConfig(BaseModel):
    """One agent type's physical parameters (data, not code)."""

    model_config = ConfigDict(extra="forbid")

    name: str
    speed_mps: float = Field(gt=0)
    perception_range_m: float = Field(gt=0)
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
    """One task: its kind, completion-time threshold and which teams it admits."""

    model_config = ConfigDict(extra="forbid")

    name: str
    kind: TaskKind
    threshold_s: float = Field(gt=0)
    allowed_types: list[str] | None = None  # None: every agent type
    required_any: list[list[str]] = Field(default_factory=list)
    n_samples: int | None = Field(default=None, ge=1)  # None: the whole space


class SamplingConfig(BaseModel):
    """How team configurations are drawn."""

    model_config = ConfigDict(extra="forbid")

    max_per_type: int = Field(default=4, ge=1)
    max_team_size: int | None = Field(default=4, ge=1)


class LabelConfig(BaseModel):
    """The validity rule: P(completion <= threshold) >= min_probability."""

    model_config = ConfigDict(extra="forbid")

    rule: Literal["k_of_n", "wilson", "clopper_pearson"] = "k_of_n"
    min_probability: float = Field(default=0.8, gt=0, le=1)
    confidence: float = Field(default=0.9, gt=0, lt=1)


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
    negative_options: dict[str, Any] = Field(default_factory=dict)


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


class ExperimentConfig(BaseModel):
    """A whole experiment: agents, tasks, sampling, simulation, labels, learning, allocation.

    The validated form of one YAML config (`load_config`, `parse_config`); unknown keys are
    errors, and every agent type, task and capability a task or mask names must be defined.

    Attributes
    ----------
    experiment : str
        Name of the experiment (letters, digits, ``_ . -``); its artifacts live in
        ``data_dir / experiment``.
    seed : int
        Base seed of every random draw (team samples, per-trial seeds).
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
    allocation : dict or None
        The allocation scenario (validated by capreq.allocate.ScenarioConfig); None skips the
        allocate and execute stages.
    runner : RunnerConfig
        Which Prefect task runner executes the trials.
    agent_type_names, task_names : list of str
        The names in config order.

    Examples
    --------
    >>> config = example_config(labeling={"rule": "wilson"})
    >>> config.agent_type_names, config.task("fetch").kind, config.labeling.min_probability
    (['scout', 'lifter'], 'pick_light', 0.8)
    >>> str(config.experiment_dir())
    'data/demo'
    >>> config.section_dump("seed", "labeling")
    {'seed': 0, 'labeling': {'rule': 'wilson', 'min_probability': 0.8, 'confidence': 0.9}}
    """

    model_config = ConfigDict(extra="forbid")

    experiment: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    seed: int = 0
    data_dir: Path = Path("data")
    agent_types: list[AgentTypeConfig]
    tasks: list[TaskConfig]
    sampling: SamplingConfig = Field(default_factory=SamplingConfig)
    sim: SimConfig = Field(default_factory=SimConfig)
    labeling: LabelConfig = Field(default_factory=LabelConfig)
    learning: LearnConfig
    allocation: dict[str, Any] | None = None  # validated by capreq.allocate.ScenarioConfig
    runner: RunnerConfig = Field(default_factory=RunnerConfig)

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
            for name in holders:
                if name not in types:
                    raise ValueError(f"learning.capability_mask[{cap}]: unknown agent type {name!r}")
        for task_name, needs in self.learning.requirement_mask.items():
            if task_name not in tasks:
                raise ValueError(f"learning.requirement_mask: unknown task {task_name!r}")
            for cap in needs:
                if cap not in caps:
                    raise ValueError(f"learning.requirement_mask[{task_name}]: unknown capability {cap!r}")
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


def load_config(path: str | Path, overrides: dict[str, Any] | None = None) -> ExperimentConfig:
    """Load and validate a YAML config; errors name the file and the field at fault.

    Parameters
    ----------
    path : str or Path
        The YAML file.
    overrides : dict, optional
        Dotted keys and values set before validation, e.g. ``{"sim.trials": 3}`` (the CLI's
        ``--set sim.trials=3``); missing sections are created.

    Returns
    -------
    ExperimentConfig
        The validated config.

    Raises
    ------
    ConfigError
        When the file is missing, is not YAML, its top level is not a mapping, an override walks
        into a value that is not a section, or a field is invalid (one line per field, naming the
        file and the field).

    Examples
    --------
    >>> import pathlib
    >>> import tempfile
    >>> text = '''
    ... experiment: demo
    ... agent_types:
    ...   - {name: scout, speed_mps: 1.0, perception_range_m: 1.5}
    ... tasks:
    ...   - {name: look, kind: explore, threshold_s: 60}
    ... learning:
    ...   capabilities: [P]
    ...   capability_mask: {P: [scout]}
    ...   requirement_mask: {look: [P]}
    ... '''
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = pathlib.Path(tmp) / "demo.yaml"
    ...     _ = path.write_text(text)
    ...     config = load_config(path, overrides={"sim.trials": 3})
    >>> config.experiment, config.agent_type_names, config.sim.trials
    ('demo', ['scout'], 3)
    >>> load_config("no/such/config.yaml")
    Traceback (most recent call last):
    ...
    capreq.errors.ConfigError: no/such/config.yaml: config file not found
    """
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{path}: config file not found")
    try:
        raw = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: top level must be a mapping")
    for dotted, value in (overrides or {}).items():
        _set_dotted(raw, dotted, value)
    return parse_config(raw, source=str(path))


def parse_config(raw: dict[str, Any], source: str = "<config>") -> ExperimentConfig:
    """Validate a config mapping, turning pydantic's report into a ConfigError naming the field.

    Parameters
    ----------
    raw : dict
        The config as plain data (what YAML gives).
    source : str, default "<config>"
        Where it came from, the start of every error line.

    Returns
    -------
    ExperimentConfig

    Raises
    ------
    ConfigError
        One line per invalid field: ``source: field.path: message``.

    Examples
    --------
    >>> parse_config({"experiment": "demo"}, source="demo.yaml")
    Traceback (most recent call last):
    ...
    capreq.errors.ConfigError: demo.yaml: agent_types: Field required
    demo.yaml: tasks: Field required
    demo.yaml: learning: Field required
    """
    try:
        return ExperimentConfig.model_validate(raw)
    except ValidationError as exc:
        lines = []
        for err in exc.errors():
            field = ".".join(str(p) for p in err["loc"]) or "<root>"
            lines.append(f"{source}: {field}: {err['msg']}")
        raise ConfigError("\n".join(lines)) from None


def example_config(**sections: Any) -> ExperimentConfig:
    """A tiny valid experiment for examples and quick tries, like scikit-learn's toy datasets.

    Two agent types, a scout (fast, sees far, lifts nothing) and a light lifter (slow, picks a
    light block in 2 s); an explore task "look" (any team, 3.5 s) and a pick task "fetch" (lifters
    only, 15 s); two capabilities, perception "P" (both types) and light manipulation "ML" (the
    lifter), "look" requiring P and "fetch" ML. Up to 2 agents per type (8 "look" teams, 2 "fetch"
    teams), 2 trials per team in a 3 m region with a 60 s time cap, no MCAP traces, one worker, and
    no `allocation` section: the whole sweep simulates in well under a second, always the same
    (seed 0), and its labels tell the types apart.

    Parameters
    ----------
    **sections
        Top-level sections (or fields) that replace the default's whole, e.g.
        ``sim={"trials": 3}`` (the other sim fields then take their `SimConfig` defaults) or
        ``allocation={"task_locations": {...}}``; validated like a YAML config.

    Returns
    -------
    ExperimentConfig
        The validated config (experiment "demo", data_dir "data").

    Raises
    ------
    ConfigError
        When a section is invalid or unknown (``example_config: field.path: message``).

    Examples
    --------
    >>> config = example_config()
    >>> config.agent_type_names, config.task_names, config.learning.capabilities
    (['scout', 'lifter'], ['look', 'fetch'], ['P', 'ML'])
    >>> config.sim.trials, config.sim.region_m, config.sim.log_traces, config.sim.workers
    (2, 3.0, False, 1)
    >>> example_config(sim={"trials": 3}).sim.region_m  # a whole section replaced: its defaults
    6.0
    >>> example_config(seed=7, sampling={"max_per_type": 1}).sampling.max_per_type
    1
    >>> example_config(sim={"trials": 0})
    Traceback (most recent call last):
    ...
    capreq.errors.ConfigError: example_config: sim.trials: Input should be greater than or equal to 1
    """
    raw: dict[str, Any] = {
        "experiment": "demo",
        "agent_types": [
            {"name": "scout", "speed_mps": 1.0, "perception_range_m": 1.5},
            {
                "name": "lifter",
                "speed_mps": 0.5,
                "perception_range_m": 1.0,
                "manipulation": "light",
                "pick_time_s": {"light": 2.0},
            },
        ],
        "tasks": [
            {"name": "look", "kind": "explore", "threshold_s": 3.5},
            {"name": "fetch", "kind": "pick_light", "threshold_s": 15.0, "allowed_types": ["lifter"]},
        ],
        "sampling": {"max_per_type": 2},
        "sim": {"trials": 2, "region_m": 3.0, "time_cap_s": 60.0, "log_traces": False, "workers": 1},
        "learning": {
            "capabilities": ["P", "ML"],
            "capability_mask": {"P": ["scout", "lifter"], "ML": ["lifter"]},
            "requirement_mask": {"look": ["P"], "fetch": ["ML"]},
        },
    }
    return parse_config({**raw, **sections}, source="example_config")


def _set_dotted(raw: dict[str, Any], dotted: str, value: Any) -> None:
    """Set raw['a']['b'] = value for dotted = 'a.b' (CLI --set overrides)."""
    *parents, leaf = dotted.split(".")
    node = raw
    for key in parents:
        node = node.setdefault(key, {})
        if not isinstance(node, dict):
            raise ConfigError(f"--set {dotted}: {key} is not a section")
    node[leaf] = value


def parse_assignments(pairs: Sequence[str]) -> dict[str, Any]:
    """CLI `--set key=value` pairs -> {dotted key: YAML-typed value}."""
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set {pair!r}: expected key=value, e.g. learning.alpha_a=0.5")
        try:
            out[key.strip()] = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ConfigError(f"--set {pair!r}: value is not valid YAML: {exc}") from exc
    return out


def apply_overrides(config: ExperimentConfig, overrides: Mapping[str, Any] | None) -> ExperimentConfig:
    """A copy of `config` with dotted overrides set, validated again (errors name the field)."""
    if not overrides:
        return config
    raw = config.model_dump(mode="json")
    for dotted, value in overrides.items():
        *parents, leaf = dotted.split(".")
        node = raw
        for key in parents:
            if node.get(key) is None:
                node[key] = {}  # an unset optional section (e.g. allocation) starts empty
            if not isinstance(node[key], dict):
                raise ConfigError(f"override {dotted}: {key} is not a section")
            node = node[key]
        node[leaf] = value
    return parse_config(raw, source="overrides")


def absolute_data_dir(config: ExperimentConfig, base: str | Path) -> ExperimentConfig:
    """A copy of `config` whose data_dir is absolute (resolved against `base` when relative)."""
    data_dir = Path(config.data_dir)
    if data_dir.is_absolute():
        return config
    return config.model_copy(update={"data_dir": (Path(base) / data_dir).resolve()})
