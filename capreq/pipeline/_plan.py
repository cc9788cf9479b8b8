"""Run planning: which stages a run forces, caches or skips; trial batches for the runners."""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from capreq.config import ExperimentConfig
from capreq.errors import ConfigError
from capreq.pipeline._stages import STAGE_SPECS, skip_reason, stage_spec


@dataclass(frozen=True)
class StagePlan:
    """What a run does with one stage: 'cache' (rerun only if stale), 'force', or 'skip'.

    Attributes
    ----------
    stage : str
        The stage's name (see STAGES).
    action : {"cache", "force", "skip"}
        "cache": run unless its cached result is still valid; "force": run; "skip": do not run.
    reason : str
        Why it is forced or skipped ("--from learn", "no allocation section", ...); "" for cache.
    """

    stage: str
    action: str
    reason: str = ""


def plan_run(
    config: ExperimentConfig, from_stage: str | None = None, only: str | None = None
) -> list[StagePlan]:
    """Plan a pipeline run: `from_stage` forces it and what follows; `only` forces one stage, no later.

    Stages before the forced one come from their cache (rerunning when stale); `allocate` and
    `execute` are skipped when the config has no `allocation` section, `execute` also when the
    config leaves out the simulator's fields (a real rig's config).

    Parameters
    ----------
    config : ExperimentConfig
        The experiment's config.
    from_stage : str, optional
        Force this stage and every later one (`capreq run --from`).
    only : str, optional
        Force this stage and skip every later one (`capreq run --only`).

    Returns
    -------
    list of StagePlan
        One plan per stage, in pipeline order (STAGES).

    Raises
    ------
    ConfigError
        When both `from_stage` and `only` are given, a stage name is unknown, or the named stage
        needs an `allocation` section the config lacks.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> [(p.stage, p.action) for p in plan_run(config, from_stage="learn")]  # doctest: +NORMALIZE_WHITESPACE
    [('sample', 'cache'), ('simulate', 'cache'), ('label', 'cache'), ('learn', 'force'),
     ('allocate', 'skip'), ('execute', 'skip'), ('visualize', 'force')]
    >>> plan_run(config, only="allocate")
    Traceback (most recent call last):
    ...
    capreq.errors.ConfigError: stage 'allocate' needs an `allocation` section in the config
    """
    if from_stage and only:
        raise ConfigError("--from and --only exclude each other: pick one")
    for name in (from_stage, only):
        if name is not None:
            stage_spec(name)
    has_allocation = config.allocation is not None
    target = only or from_stage
    if target and stage_spec(target).needs_allocation and not has_allocation:
        raise ConfigError(f"stage {target!r} needs an `allocation` section in the config")
    plans, forcing = [], False
    for spec in STAGE_SPECS:
        forcing = forcing or spec.name == target
        if skip_reason(config, spec):
            plans.append(StagePlan(spec.name, "skip", skip_reason(config, spec)))
        elif only and forcing and spec.name != only:
            plans.append(StagePlan(spec.name, "skip", f"--only {only}"))
        elif forcing:
            plans.append(StagePlan(spec.name, "force", f"--{'only' if only else 'from'} {target}"))
        else:
            plans.append(StagePlan(spec.name, "cache"))
    return plans


def team_batches(teams: pd.DataFrame, n_batches: int) -> list[pd.DataFrame]:
    """Split the team rows into at most n_batches coarse, deterministic, cost-balanced batches."""
    n = max(1, min(n_batches, len(teams)))
    # Interleave rows so every batch gets a share of each task (tasks differ a lot in trial cost).
    return [teams.iloc[i::n].reset_index(drop=True) for i in range(n) if len(teams.iloc[i::n])]
