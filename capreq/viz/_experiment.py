"""Recordings of an experiment's artifacts: the visualize stage's under data/<experiment>/recordings/,
`capreq view`'s under data/<experiment>/views/ (the stage removes recordings it did not write)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from capreq.allocate import load_plan
from capreq.artifacts import (
    ACTIVE_ROUNDS_FILE,
    EVALUATION_FILES,
    RECORDING_FILES,
    TRACES_DIR,
    VIEWS_DIR,
    artifact_path,
)
from capreq.config import ExperimentConfig
from capreq.errors import DataError
from capreq.io import read_json
from capreq.model import load_model
from capreq.trials.trace import read_trial_mcap
from capreq.viz._bootstrap import bootstrap_tab, log_bootstrap
from capreq.viz._evaluation import evaluation_blueprint, log_evaluation
from capreq.viz._model import log_model, model_blueprint
from capreq.viz._plan import log_plan_scene, plan_blueprint
from capreq.viz._plan_scene import plan_scene, playback_speed
from capreq.viz._recording import save_recording
from capreq.viz._rounds import log_active_rounds, rounds_tab
from capreq.viz._style import type_colors
from capreq.viz._trial import log_trials, trial_blueprint
from capreq.viz._trial_mcap import log_mcap_native, log_trial_mcap


def recordings_dir(config: ExperimentConfig) -> Path:
    """data/<experiment>/recordings: the visualize stage's recordings (it removes any other there)."""
    return artifact_path(config.experiment_dir(), "recordings")


def views_dir(config: ExperimentConfig) -> Path:
    """data/<experiment>/views: where `capreq view` writes, apart from the visualize stage's folder."""
    return config.experiment_dir() / VIEWS_DIR


def trace_paths(config: ExperimentConfig, task: str, team_id: str, trial: int | None = None) -> list[Path]:
    """The MCAP trace(s) of one team at one task (every trial when `trial` is None), in trial order."""
    config.task(task)  # names an unknown task
    folder = config.experiment_dir() / TRACES_DIR / task / team_id
    if trial is not None:
        paths = [folder / f"{trial}.mcap"]
    else:
        paths = sorted(folder.glob("*.mcap"), key=lambda p: int(p.stem) if p.stem.isdigit() else 1 << 30)
    found = [p for p in paths if p.exists()]
    if not found:
        raise DataError(
            f"no trace for task {task!r}, team {team_id}"
            + (f", trial {trial}" if trial is not None else "")
            + f" under {folder.parent}; "
            f"teams with traces: {_teams_with_traces(folder.parent)}"
        )
    return found


def _teams_with_traces(task_dir: Path, limit: int = 12) -> str:
    """A short list of the team folders that hold traces (to name in an error)."""
    teams = sorted(p.name for p in task_dir.glob("*") if p.is_dir() and any(p.glob("*.mcap")))
    if not teams:
        return "none (run the simulate stage first)"
    return ", ".join(teams[:limit]) + (f", ... ({len(teams)} in all)" if len(teams) > limit else "")


def traced_teams(config: ExperimentConfig, task: str) -> pd.DataFrame:
    """The teams of a task that have traces: team_id, traces, and (when labelled) n_success and valid."""
    config.task(task)
    task_dir = config.experiment_dir() / TRACES_DIR / task
    rows = [
        {"team_id": p.name, "traces": len(list(p.glob("*.mcap")))}
        for p in sorted(task_dir.glob("*"))
        if p.is_dir() and any(p.glob("*.mcap"))
    ]
    table = pd.DataFrame(rows, columns=["team_id", "traces"])
    labels = _optional_parquet(artifact_path(config.experiment_dir(), "labels"))
    if labels is not None and len(table):
        mine = labels.loc[
            labels["task"] == task, [c for c in ("team_id", "n_success", "valid") if c in labels.columns]
        ]
        table = table.merge(mine.astype({"team_id": str}), on="team_id", how="left")
    return table


def record_trial(
    config: ExperimentConfig,
    task: str,
    team_id: str,
    trial: int | None = None,
    out: str | Path | None = None,
    with_mcap: bool = True,
    *,
    folder: str | Path | None = None,
) -> Path:
    """One team's trial(s) from their MCAP traces: our 2-D overlay plus rerun's native MCAP import.

    Written to `out`, else to ``trial_<task>_<team>[_<trial>].rrd`` in `folder` (default: the
    experiment's recordings/).
    """
    paths = trace_paths(config, task, team_id, trial)
    records = [read_trial_mcap(path) for path in paths]
    colors = type_colors(config.agent_type_names)
    name = f"trial_{task}_{team_id}" + (f"_{trial}" if trial is not None else "")

    def build(rec: Any) -> Any:
        prefixes = log_trials(rec, records, f"{task}/{team_id}", colors)
        if with_mcap:
            for prefix, path in zip(prefixes, paths, strict=True):
                log_mcap_native(rec, path, f"{prefix}/mcap")
        longest = max((float(r.times[-1]) for r in records if len(r.times)), default=0.0)
        return trial_blueprint(
            prefixes,
            title=f"{task}, team {team_id}",
            with_mcap=with_mcap,
            region_m=records[0].region_m,
            speed=playback_speed(longest, 20.0),
        )

    return save_recording(Path(out) if out else Path(folder or recordings_dir(config)) / f"{name}.rrd", build)


def _optional_parquet(path: Path) -> pd.DataFrame | None:
    """A Parquet artifact if it exists."""
    return pd.read_parquet(path) if path.exists() else None


def record_model(
    config: ExperimentConfig, out: str | Path | None = None, *, folder: str | Path | None = None
) -> Path:
    """The learned model against the labels (teams per task, boundary, errors) and the label table;
    with active sampling, its rounds too (`log_active_rounds`)."""
    exp_dir = config.experiment_dir()
    model = load_model(exp_dir)
    labels = _optional_parquet(artifact_path(exp_dir, "labels"))
    table = _optional_parquet(artifact_path(exp_dir, "label_table"))

    boot = artifact_path(exp_dir, "bootstrap")  # the learn stage's bootstrap, when learning.bootstrap is set
    boot_report = read_json(boot) if boot.exists() else None
    # the sample stage's rounds, when sampling.strategy is active
    rounds = _optional_parquet(artifact_path(exp_dir, "teams").parent / ACTIVE_ROUNDS_FILE)

    def build(rec: Any) -> Any:
        plots = log_model(rec, model, labels, label_table=table)
        tabs = []
        if boot_report and boot_report.get("n_boot"):
            log_bootstrap(rec, boot_report)
            tabs.append(bootstrap_tab(boot_report))
        if rounds is not None and len(rounds):
            tabs.append(rounds_tab(log_active_rounds(rec, model, rounds)))
        return model_blueprint(model, plots, extra_tabs=tabs)

    return save_recording(
        Path(out) if out else Path(folder or recordings_dir(config)) / RECORDING_FILES["model"], build
    )


def plan_inputs(
    config: ExperimentConfig, exp_dir: str | Path | None = None
) -> tuple[Any, Any, Any, pd.DataFrame | None]:
    """(scenario, problem, result, execution) of an experiment's allocate/execute artifacts.

    `capreq.allocate.load_plan` reads the plan; the execution table is there once the execute stage ran.
    """
    exp_dir = config.experiment_dir() if exp_dir is None else Path(exp_dir)
    scenario, problem, result = load_plan(config, exp_dir)
    return scenario, problem, result, _optional_parquet(artifact_path(exp_dir, "execution"))


def record_plan(
    config: ExperimentConfig, out: str | Path | None = None, *, folder: str | Path | None = None
) -> Path:
    """The plan on the scenario map, agents moving on mission_time, execution against thresholds.

    Written to `out`, else to plan.rrd in `folder` (default: the experiment's recordings/).
    """
    scenario, problem, result, execution = plan_inputs(config)
    scene = plan_scene(
        scenario, problem, result, title=config.experiment, region_m=config.sim.region_m, execution=execution
    )

    def build(rec: Any) -> Any:
        log_plan_scene(rec, scene, execution)
        return plan_blueprint(scene)

    return save_recording(
        Path(out) if out else Path(folder or recordings_dir(config)) / RECORDING_FILES["plan"], build
    )


def evaluation_table(path: str | Path) -> tuple[pd.DataFrame, Path]:
    """An evaluation table and its folder, from evaluation.parquet or a folder holding it."""
    path = Path(path)
    table = path / EVALUATION_FILES["table"] if path.is_dir() else path
    if not table.exists():
        raise DataError(f"{table}: evaluation table not found (run `capreq evaluate` first)")
    return pd.read_parquet(table), table.parent


def record_evaluation(path: str | Path, out: str | Path | None = None) -> Path:
    """Error and fit time per case from an evaluation table."""
    df, folder = evaluation_table(path)
    return save_recording(
        Path(out) if out else folder / EVALUATION_FILES["recording"],
        lambda rec: evaluation_blueprint(log_evaluation(rec, df)),
    )


def showcase_trials(
    trials: pd.DataFrame, *, teams_per_task: int = 1, max_trials: int = 3
) -> list[tuple[str, list[str]]]:
    """Trials worth a recording: per task the first teams that have traces -> (entity prefix, traces)."""
    if "trace" not in trials.columns:
        return []
    logged = trials[trials["trace"].astype(str) != ""]
    picks = []
    for task, rows in logged.groupby("task", sort=False):
        for team, team_rows in list(rows.groupby("team_id", sort=False))[:teams_per_task]:
            traces = team_rows["trace"].astype(str).tolist()[:max_trials]
            picks.append((f"trials/{task}/{team}", traces))
    return picks


def record_showcase(config: ExperimentConfig, out: str | Path | None = None) -> Path | None:
    """A few trials per task side by side, from their MCAP logs (None when no trace was logged)."""
    exp_dir = config.experiment_dir()
    trials = pd.read_parquet(artifact_path(exp_dir, "trials"))
    if "trace" in trials.columns:  # a trace deleted by hand is skipped, not an error
        trials = trials[[bool(t) and (exp_dir / str(t)).is_file() for t in trials["trace"]]]
    picks = showcase_trials(trials)
    if not picks:
        return None

    def build(rec: Any) -> Any:
        prefixes = []
        for prefix, traces in picks:
            for i, trace in enumerate(traces):
                prefixes.append(f"{prefix}/{i}")
                log_trial_mcap(rec, exp_dir / trace, prefixes[-1])
        return trial_blueprint(prefixes)

    return save_recording(Path(out) if out else recordings_dir(config) / RECORDING_FILES["trials"], build)


def record_experiment(config: ExperimentConfig) -> list[Path]:
    """Every recording the experiment's artifacts allow: model.rrd, trials.rrd (when traces were
    logged), plan.rrd (when planned); a recording this config no longer makes is removed."""
    written = [record_model(config)]
    showcase = record_showcase(config)
    if showcase is not None:
        written.append(showcase)
    if config.allocation is not None and artifact_path(config.experiment_dir(), "allocation_report").exists():
        written.append(record_plan(config))
    for old in recordings_dir(config).glob("*.rrd"):
        if old not in written:
            old.unlink()
    return written
