"""A pipeline run resolved once: the config with its overrides, the stage plans and what the console needs.

`resolve_run` is the one place a run is worked out, whoever starts it: `capreq run` resolves it from
the config file and its `--set` pairs before Prefect starts (so a bad stage name or override fails in
one line), a deployment's flow run from its parameters. The flow then runs the `RunPlan` as it is:
it applies no override and plans no stage again.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict

from capreq.config import ExperimentConfig, absolute_data_dir, apply_overrides, load_config
from capreq.errors import ConfigError
from capreq.pipeline._plan import StagePlan, plan_run
from capreq.pipeline._summary import RunSummary

# The config fields that say where the artifacts are: data_dir / experiment.
LOCATION_FIELDS = ("data_dir", "experiment")


class RunPlan(BaseModel):
    """One pipeline run, resolved: what the flow runs and what `capreq run` prints about it.

    Attributes
    ----------
    config : ExperimentConfig
        The config with the overrides applied and an absolute data_dir.
    stages : tuple of StagePlan
        Per stage (in pipeline order) whether the run forces, caches or skips it (`plan_run`).
    from_stage, only : str, optional
        The `--from` / `--only` the run was asked for.
    overrides : dict
        The `--set` pairs as dotted keys and values (already in `config`; kept for the summary and
        the flow run's name).
    config_path : Path, optional
        The config file the run was resolved from (None for a config given as an object).
    views_find_it : bool
        Whether `capreq view -c CONFIG` (the config without the overrides) finds this run's artifacts.
    """

    model_config = ConfigDict(frozen=True)

    config: ExperimentConfig
    stages: tuple[StagePlan, ...]
    from_stage: str | None = None
    only: str | None = None
    overrides: dict[str, Any] = {}
    config_path: Path | None = None
    views_find_it: bool = True

    @property
    def experiment_dir(self) -> Path:
        """Where the run's artifacts land (absolute)."""
        return self.config.experiment_dir()

    def run_name(self) -> str:
        """The flow run's name in the UI (see `run_name`)."""
        return run_name(self.config.experiment, self.from_stage, self.only, self.overrides)

    def new_summary(self) -> RunSummary:
        """An empty summary of this run, for the flow to fill."""
        return RunSummary(
            experiment=self.config.experiment,
            from_stage=self.from_stage,
            only=self.only,
            overrides=dict(self.overrides),
            experiment_dir=self.experiment_dir,
            config_path=self.config_path,
            views_find_it=self.views_find_it,
        )


def resolve_run(
    config: ExperimentConfig | str | Path,
    from_stage: str | None = None,
    only: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    base: str | Path | None = None,
) -> RunPlan:
    """Resolve a pipeline run: apply the overrides once, make data_dir absolute, plan the stages.

    Parameters
    ----------
    config : ExperimentConfig or path
        The config, or the YAML file to load it from (`capreq run CONFIG`).
    from_stage, only : str, optional
        `--from` / `--only` (see `plan_run`).
    overrides : mapping, optional
        Dotted keys and values (`--set key=value`, parsed).
    base : path, optional
        What a relative data_dir resolves against; the working directory by default.

    Returns
    -------
    RunPlan

    Raises
    ------
    ConfigError
        A missing or invalid config, an override that does not validate, an unknown stage name,
        `--from` with `--only`, or a stage that needs an `allocation` section the config lacks.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> plan = resolve_run(example_config(), only="learn", overrides={"learning.alpha_a": 0.5}, base="/tmp")
    >>> plan.config.learning.alpha_a, plan.experiment_dir.is_absolute(), plan.run_name()
    (0.5, True, 'demo --only learn --set learning.alpha_a=0.5')
    >>> [p.stage for p in plan.stages if p.action == "force"], plan.views_find_it
    (['learn'], True)
    >>> resolve_run(example_config(), from_stage="lern")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    capreq.errors.ConfigError: unknown stage 'lern'; stages: sample, simulate, label, ...
    """
    overrides = dict(overrides or {})
    base = Path.cwd() if base is None else Path(base)
    if isinstance(config, ExperimentConfig):
        given, config_path = config, None
        resolved = absolute_data_dir(apply_overrides(config, overrides), base)
        views_find_it = absolute_data_dir(given, base).experiment_dir() == resolved.experiment_dir()
    else:
        config_path = Path(config)
        resolved = absolute_data_dir(load_config(config_path, overrides), base)
        views_find_it = _views_find_it(config_path, resolved, overrides, base)
    return RunPlan(
        config=resolved,
        stages=tuple(plan_run(resolved, from_stage, only)),
        from_stage=from_stage,
        only=only,
        overrides=overrides,
        config_path=config_path,
        views_find_it=views_find_it,
    )


def _views_find_it(path: Path, resolved: ExperimentConfig, overrides: dict[str, Any], base: Path) -> bool:
    """Whether `capreq view -c PATH`, which loads the file without the overrides, finds `resolved`'s folder.

    Only an override of data_dir or experiment can move the folder; then the file's own location
    decides (a file that is no valid config without the overrides is one `capreq view` cannot use).
    """
    if not any(key in overrides for key in LOCATION_FIELDS):
        return True
    try:
        as_configured = absolute_data_dir(load_config(path), base)
    except ConfigError:
        return False
    return as_configured.experiment_dir() == resolved.experiment_dir()


def run_name(
    experiment: str, from_stage: str | None, only: str | None, overrides: Mapping[str, Any] | None
) -> str:
    """A pipeline run's name: the experiment, then its flags and overrides as typed on the command line.

    Examples
    --------
    >>> run_name("tiny", None, "label", {"learning.alpha_a": 0.5})
    'tiny --only label --set learning.alpha_a=0.5'
    """
    words = [experiment]
    for flag, value in (("--from", from_stage), ("--only", only)):
        if value:
            words.append(f"{flag} {value}")
    words += [f"--set {key}={value}" for key, value in (overrides or {}).items()]
    return " ".join(words)
