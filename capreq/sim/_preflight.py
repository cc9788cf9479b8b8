"""What the config alone shows about simulating it, checked before the first trial runs."""

from __future__ import annotations

from pathlib import Path

from capreq.config import ExperimentConfig, require_simulator_fields
from capreq.errors import ConfigError
from capreq.sim._evaluators import Evaluator
from capreq.sim._world import block_kinds, can_lift
from capreq.trials import kept_imported_trials


def check_simulation(
    config: ExperimentConfig, evaluator: Evaluator | str | None = None, *, exp_dir: str | Path | None = None
) -> None:
    """Refuse a simulation that cannot run or whose every trial of a task must fail.

    With capreq's simulator (no `evaluator` and no ``sim.evaluator``) every agent type needs its
    `speed_mps` and `perception_range_m` and every task its `kind`, and some agent type a task
    allows must lift each kind of block the task holds (`can_lift`). A user's evaluator decides for
    itself, so only its spelling is checked (by the sweep). An experiment whose trials were
    imported simulates nothing: with `exp_dir`, its imported trials are checked against the config
    instead (`capreq.trials.kept_imported_trials`).

    Parameters
    ----------
    config : ExperimentConfig
        The experiment config.
    evaluator : Evaluator or str, optional
        The evaluator the sweep will use instead of the simulator, if any.
    exp_dir : str or Path, optional
        The experiment's folder, when a pipeline run is about to start there.

    Raises
    ------
    ConfigError
        Naming the missing fields, or the task and the block kind nobody it allows can lift.
    DataError, ConfigError
        With `exp_dir` holding imported trials, when they no longer fit the import or the config.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> check_simulation(config)
    >>> heavy = config.tasks[1].model_copy(update={"kind": "pick_heavy"})
    >>> check_simulation(config.model_copy(update={"tasks": [config.tasks[0], heavy]}))
    Traceback (most recent call last):
    ...
    capreq.errors.ConfigError: tasks[fetch]: no agent type it allows (['lifter']) can lift its heavy \
blocks (manipulation: lifter light), so every trial would fail; allow a type with manipulation heavy
    """
    if exp_dir is not None and kept_imported_trials(config, exp_dir) is not None:
        return
    if evaluator is not None or config.sim.evaluator is not None:
        return
    require_simulator_fields(config)
    by_name = {agent.name: agent for agent in config.agent_types}
    for task in config.tasks:
        allowed = task.allowed_types or config.agent_type_names
        blocks = block_kinds(task.kind, config.sim.n_blocks) if task.kind is not None else ()
        for block in sorted(set(blocks)):
            if not any(can_lift(by_name[name], block) for name in allowed):
                hands = ", ".join(f"{name} {by_name[name].manipulation}" for name in allowed)
                need = "heavy" if block == "heavy" else "light or heavy"
                raise ConfigError(
                    f"tasks[{task.name}]: no agent type it allows ({list(allowed)}) can lift its {block} "
                    f"blocks (manipulation: {hands}), so every trial would fail; allow a type with "
                    f"manipulation {need}"
                )
