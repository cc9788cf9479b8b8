"""The visualize stage as a Prefect task: rerun recordings (.rrd) and the report's figures (.png)."""

from __future__ import annotations

from typing import Any

from prefect import task

from capreq.config import ExperimentConfig
from capreq.pipeline import artifact_path, stage_outputs
from capreq.viz import analytics_off, record_experiment, write_figures
from tasks.common import log, stage_policy


@task(name="visualize", cache_policy=stage_policy("visualize"), persist_result=True)
def visualize(config: ExperimentConfig, exp_dir: str, inputs: dict[str, Any]) -> dict[str, Any]:
    """Save recordings/model.rrd, trials.rrd (when traces were logged), plan.rrd (when planned) and the
    figures under report/ (model heatmaps and boundaries; the plan map when planned)."""
    analytics_off()
    written = record_experiment(config)
    log(f"recordings: {', '.join(p.name for p in written)} in {artifact_path(exp_dir, 'recordings')}")
    figures = write_figures(exp_dir, config)
    log(f"figures: {', '.join(p.name for p in figures.values())} in {artifact_path(exp_dir, 'report')}")
    return stage_outputs(exp_dir, "visualize")
