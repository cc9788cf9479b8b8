"""The visualize stage as a Prefect task: rerun recordings (.rrd) and the report's figures (.png)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from prefect import task

from capreq.config import ExperimentConfig
from capreq.io import read_parquet
from capreq.model import CapabilityModel
from capreq.pipeline import artifact_path, stage_outputs
from capreq.viz import (
    analytics_off,
    log_model,
    log_plan,
    log_trial_mcap,
    model_blueprint,
    plan_blueprint,
    save_recording,
    showcase_trials,
    trial_blueprint,
    write_figures,
)
from tasks.common import log, stage_policy


@task(name="visualize", cache_policy=stage_policy("visualize"), persist_result=True)
def visualize(config: ExperimentConfig, exp_dir: str, inputs: dict[str, Any]) -> dict[str, Any]:
    """Save recordings/model.rrd, trials.rrd (when traces were logged), plan.rrd (when planned) and the
    figures under report/ (model heatmaps and boundaries; the plan map when planned)."""
    analytics_off()
    out = artifact_path(exp_dir, "recordings")
    written = [_model_recording(config, Path(exp_dir), out / "model.rrd")]
    trials = _trials_recording(Path(exp_dir), out / "trials.rrd")
    if trials is not None:
        written.append(trials)
    if artifact_path(exp_dir, "allocation_report").exists():
        written.append(_plan_recording(config, Path(exp_dir), out / "plan.rrd"))
    for old in out.glob("*.rrd"):
        if old not in written:  # a recording of a stage this config no longer runs
            old.unlink()
    log(f"recordings: {', '.join(p.name for p in written)} in {out}")
    figures = write_figures(exp_dir, config)
    log(f"figures: {', '.join(p.name for p in figures.values())} in {artifact_path(exp_dir, 'report')}")
    return stage_outputs(exp_dir, "visualize")


def _model_recording(config: ExperimentConfig, exp_dir: Path, path: Path) -> Path:
    """A, b, the labelled teams against the learned boundary, errors."""
    model = CapabilityModel.from_json(artifact_path(exp_dir, "model"))
    labels = read_parquet(artifact_path(exp_dir, "labels"))
    table_path = artifact_path(exp_dir, "label_table")
    table = read_parquet(table_path) if table_path.exists() else None

    def build(rec: Any) -> Any:
        plots = log_model(rec, model, labels, label_table=table)
        return model_blueprint(model, plots)

    return save_recording(path, build, recording_id=f"{config.experiment}-model")


def _trials_recording(exp_dir: Path, path: Path) -> Path | None:
    """A few trials per task from their MCAP logs (None when the sweep logged no traces)."""
    trials = read_parquet(artifact_path(exp_dir, "trials"))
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

    return save_recording(path, build, recording_id=f"{exp_dir.name}-trials")


def _plan_recording(config: ExperimentConfig, exp_dir: Path, path: Path) -> Path:
    """The plan on the scenario map, agents moving along their routes, executed times if any."""
    from tasks.allocate import load_plan

    scenario, problem, result = load_plan(config, exp_dir)
    execution_path = artifact_path(exp_dir, "execution")
    execution = read_parquet(execution_path) if execution_path.exists() else None

    def build(rec: Any) -> Any:
        scene = log_plan(rec, scenario, problem, result, execution)
        return plan_blueprint(scene)

    return save_recording(path, build, recording_id=f"{config.experiment}-plan")
