"""Checks of a validated config that span sections: the simulator's fields and the size of the work.

A real rig's config may leave out what only the simulator reads (`speed_mps`, `perception_range_m`,
a task's `kind`); `require_simulator_fields` names what is missing once something must simulate.
`check_sizes` refuses, when the config is read, work too large to enumerate or to run: the candidate
teams of a task's space, the trials of a sweep and the memory their enumeration would take.
"""

from __future__ import annotations

import math

from capreq.config._schema import ExperimentConfig
from capreq.errors import ConfigError

# The simulator reads these; `speed_mps` also gives the plan's travel times.
SIMULATOR_AGENT_FIELDS = ("speed_mps", "perception_range_m")
SIMULATOR_TASK_FIELDS = ("kind",)
PLAN_AGENT_FIELDS = ("speed_mps",)

# Limits of one config (docs/errors.md lists them). The space of a task is enumerated as the box of
# per-type counts, (max_per_type + 1) ** allowed types, before the team-size cap filters it.
MAX_CANDIDATE_TEAMS = 2_000_000  # boxes this large take ~0.5 s and ~200 MB to enumerate
MAX_TRIALS = 1_000_000  # sweep trials (teams x sim.trials): ~14 h of the case study on 2 cores
BYTES_PER_CANDIDATE_COUNT = 8  # one int64 per agent type and candidate team, twice (grid and teams)
BYTES_PER_TRIAL = 1_000  # a trial's to-do entry and its row (a dict) while the sweep gathers them
# Steps of one simulated trial (sim.time_cap_s / sim.dt_s): a step of a few robots takes ~0.15-0.3 ms,
# so the limit is a few minutes of one core per trial (the case study takes 1,200 steps).
MAX_TRIAL_STEPS = 1_000_000
SECONDS_PER_STEP = 2e-4  # for the message: roughly what one step of a small team costs


def missing_fields(
    config: ExperimentConfig, agent_fields: tuple[str, ...], task_fields: tuple[str, ...] = ()
) -> list[str]:
    """The named fields left unset, as ``agent_types[name].field`` and ``tasks[name].field``.

    Parameters
    ----------
    config : ExperimentConfig
        The experiment config.
    agent_fields, task_fields : tuple of str
        Fields of every agent type and of every task that must be set.

    Returns
    -------
    list of str
        One entry per unset field, in config order.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> missing_fields(config, SIMULATOR_AGENT_FIELDS, SIMULATOR_TASK_FIELDS)
    []
    >>> look = {"name": "look", "threshold_s": 3.5}
    >>> rig = example_config(tasks=[look, {"name": "fetch", "kind": "pick_light", "threshold_s": 15}])
    >>> missing_fields(rig, SIMULATOR_AGENT_FIELDS, SIMULATOR_TASK_FIELDS)
    ['tasks[look].kind']
    """
    missing = [
        f"agent_types[{agent.name}].{field}"
        for agent in config.agent_types
        for field in agent_fields
        if getattr(agent, field) is None
    ]
    missing += [
        f"tasks[{task.name}].{field}"
        for task in config.tasks
        for field in task_fields
        if getattr(task, field) is None
    ]
    return missing


def require_simulator_fields(config: ExperimentConfig, purpose: str = "simulating trials") -> None:
    """Raise a ConfigError listing every simulator field the config leaves out.

    Parameters
    ----------
    config : ExperimentConfig
        The experiment config.
    purpose : str, default "simulating trials"
        What needs them, for the message.

    Raises
    ------
    ConfigError
        When some agent type lacks `speed_mps` or `perception_range_m`, or some task its `kind`.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> rig = example_config(agent_types=[{"name": "scout"}, {"name": "lifter", "speed_mps": 0.5}])
    >>> require_simulator_fields(rig)
    Traceback (most recent call last):
    ...
    capreq.errors.ConfigError: simulating trials needs the simulator fields agent_types[scout].speed_mps, \
agent_types[scout].perception_range_m, agent_types[lifter].perception_range_m (a real rig's config \
may leave them out to import trials, learn and plan: docs/rig.md)
    """
    missing = missing_fields(config, SIMULATOR_AGENT_FIELDS, SIMULATOR_TASK_FIELDS)
    if missing:
        raise ConfigError(
            f"{purpose} needs the simulator fields {', '.join(missing)} (a real rig's config may "
            "leave them out to import trials, learn and plan: docs/rig.md)"
        )


def require_plan_fields(config: ExperimentConfig) -> None:
    """Raise a ConfigError naming every agent type without the `speed_mps` the plan's travel needs.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> require_plan_fields(example_config(agent_types=[{"name": "scout"}, {"name": "lifter"}]))
    Traceback (most recent call last):
    ...
    capreq.errors.ConfigError: planning needs each agent type's travel speed: set \
agent_types[scout].speed_mps, agent_types[lifter].speed_mps
    """
    missing = missing_fields(config, PLAN_AGENT_FIELDS)
    if missing:
        raise ConfigError(f"planning needs each agent type's travel speed: set {', '.join(missing)}")


def candidate_teams(config: ExperimentConfig, task_name: str) -> int:
    """How many count vectors enumerating a task's space walks: the box over its allowed types.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()  # two per type; fetch allows the lifter only
    >>> candidate_teams(config, "look"), candidate_teams(config, "fetch")
    (9, 3)
    """
    task = config.task(task_name)
    n_free = len(task.allowed_types) if task.allowed_types is not None else len(config.agent_types)
    return (config.sampling.max_per_type + 1) ** n_free


def space_upper_bound(config: ExperimentConfig, task_name: str) -> int:
    """An upper bound on a task's team count (the box, cut by the team-size cap; no empty team).

    Examples
    --------
    >>> from capreq.config import example_config
    >>> space_upper_bound(example_config(), "look")  # 0..2 of two types, at most 4 agents
    8
    """
    task = config.task(task_name)
    n_free = len(task.allowed_types) if task.allowed_types is not None else len(config.agent_types)
    per_type, cap = config.sampling.max_per_type, config.sampling.max_team_size
    if cap is None or cap >= per_type * n_free:
        return (per_type + 1) ** n_free - 1
    # ways[s]: count vectors over the types so far summing to s (each count 0..per_type)
    ways = [1] + [0] * cap
    for _ in range(n_free):
        ways = [sum(ways[s - c] for c in range(min(per_type, s) + 1)) for s in range(cap + 1)]
    return sum(ways) - 1


def check_sizes(config: ExperimentConfig, source: str = "<config>") -> None:
    """Refuse work too large to enumerate or run, naming the field and the limit (fast: no enumeration).

    Parameters
    ----------
    config : ExperimentConfig
        A validated config.
    source : str, default "<config>"
        Where it came from, the start of the message.

    Raises
    ------
    ConfigError
        When one trial would take more than `MAX_TRIAL_STEPS` steps (fields ``sim.time_cap_s`` and
        ``sim.dt_s``), a task's candidate teams exceed `MAX_CANDIDATE_TEAMS` (``sampling.max_per_type``),
        or the sweep's trials (sampled teams x ``sim.trials``) exceed `MAX_TRIALS` (field
        ``sim.trials``); the message gives the size, the estimated memory and the limit.

    Examples
    --------
    >>> from capreq.config import SamplingConfig, example_config
    >>> config = example_config().model_copy(update={"sampling": SamplingConfig(max_per_type=2000)})
    >>> check_sizes(config, "demo.yaml")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    capreq.errors.ConfigError: demo.yaml: sampling.max_per_type: 2000 gives task 'look' 2001^2 = \
4,004,001 candidate teams to enumerate (about 244.4 MiB); the limit is 2,000,000 (...)
    """
    _check_trial_steps(config, source)
    per_type = config.sampling.max_per_type
    for task in config.tasks:
        n_free = len(task.allowed_types) if task.allowed_types is not None else len(config.agent_types)
        # log-space first: 1001 ** 50 is an exact int but needs no building to be refused
        if n_free * math.log10(per_type + 1) > math.log10(MAX_CANDIDATE_TEAMS):
            size = (per_type + 1) ** n_free
            memory = 2 * size * (n_free + len(config.agent_types)) * BYTES_PER_CANDIDATE_COUNT
            raise ConfigError(
                f"{source}: sampling.max_per_type: {per_type} gives task {task.name!r} "
                f"{per_type + 1}^{n_free} = {_big(size)} candidate teams to enumerate (about "
                f"{_bytes(memory)}); the limit is {MAX_CANDIDATE_TEAMS:,} (lower max_per_type or "
                "narrow the task's allowed_types)"
            )
    teams = 0
    for task in config.tasks:
        bound = space_upper_bound(config, task.name)
        teams += min(bound, task.n_samples) if task.n_samples is not None else bound
    trials = teams * config.sim.trials
    if trials > MAX_TRIALS:
        raise ConfigError(
            f"{source}: sim.trials: {config.sim.trials} trials of up to {teams:,} teams is "
            f"{_big(trials)} trials (about {_bytes(trials * BYTES_PER_TRIAL)} of trial rows); the limit "
            f"is {MAX_TRIALS:,} (lower sim.trials or sample fewer teams with tasks[*].n_samples)"
        )


def _check_trial_steps(config: ExperimentConfig, source: str) -> None:
    """Refuse a clock whose trials take too many steps (sim.time_cap_s / sim.dt_s > MAX_TRIAL_STEPS)."""
    sim = config.sim
    steps = sim.time_cap_s / sim.dt_s
    if math.isfinite(steps) and math.ceil(steps - 1e-9) <= MAX_TRIAL_STEPS:  # the engine's count
        return
    hours = steps * SECONDS_PER_STEP / 3600
    size = f"{steps:.3g} steps a trial (about {hours:.3g} h of one core)"
    if not math.isfinite(steps):
        size = "a trial without end"
    raise ConfigError(
        f"{source}: sim.time_cap_s / sim.dt_s: {sim.time_cap_s:g} s / {sim.dt_s:g} s is {size}; the "
        f"limit is {MAX_TRIAL_STEPS:,} steps (raise sim.dt_s or lower sim.time_cap_s)"
    )


def _big(number: int) -> str:
    """An exact count with thousands separators, or its power of ten when it is huge."""
    return f"{number:,}" if number < 10**12 else f"{number:.2e}"


def _bytes(size: float) -> str:
    """A byte count in the largest binary unit below it."""
    units = ("B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB")
    power = min(int(math.log(max(size, 1), 1024)), len(units) - 1)
    return f"{size / 1024**power:.1f} {units[power]}"
