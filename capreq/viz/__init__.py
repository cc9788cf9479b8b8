"""Seeing it: rerun recordings (one `log_*` per concern, each into an explicit
rerun.RecordingStream) and the report's matplotlib figures.

- trials: `log_trial`, `log_trials` (side by side), `log_trial_mcap` (the MCAP, imported natively)
- the learned model: `log_model` (A, b, teams per task against the learned boundary, errors)
- the plan: `plan_scene` (the scene as data) and `log_plan` (map, routes, agents moving on
  `mission_time`, schedule vs thresholds)
- the evaluation: `log_evaluation` (error and fit time per case)
- active sampling: `log_active_rounds` (each round's teams, the told and implied region growing), `rounds_tab`
- an experiment's artifacts: `record_experiment` (every recording they allow), `record_model`,
  `record_plan`, `record_showcase` (a few trials per task), `record_trial`, `record_evaluation`
- figures: `write_figures` (model heatmaps, learned boundaries, plan map, error distribution,
  the bootstrap's `bootstrap_figure`), `pattern_figure` (error and pattern F1 of learned sparsity
  patterns); the bootstrap in the model view: `log_bootstrap`, `bootstrap_tab`

`save_recording(path, builder)` runs a builder against a stream saved atomically as .rrd; the
`*_blueprint` functions give each recording a useful first layout; `serve_web` and `spawn_viewer`
open recordings. See docs/viewing.md.
"""

from __future__ import annotations

from capreq.viz._active import plot_operating_characteristic, plot_sampling_curves
from capreq.viz._bootstrap import bootstrap_figure, bootstrap_tab, log_bootstrap
from capreq.viz._evaluation import evaluation_blueprint, log_evaluation
from capreq.viz._experiment import (
    record_evaluation,
    record_experiment,
    record_model,
    record_plan,
    record_showcase,
    record_trial,
    showcase_trials,
    traced_teams,
    views_dir,
)
from capreq.viz._figures import error_distribution, model_boundaries, model_heatmaps, plan_map, write_figures
from capreq.viz._model import log_model, model_blueprint
from capreq.viz._pattern import pattern_figure
from capreq.viz._plan import log_plan, log_plan_scene, plan_blueprint
from capreq.viz._plan_scene import PlanScene, plan_scene
from capreq.viz._recording import analytics_off, read_recording, save_recording
from capreq.viz._rounds import log_active_rounds, rounds_tab
from capreq.viz._trial import log_trial, log_trials, trial_blueprint
from capreq.viz._trial_mcap import log_trial_mcap
from capreq.viz._viewer import ViewerError, WebViewer, serve_web, spawn_viewer

__all__ = [
    "PlanScene",
    "ViewerError",
    "WebViewer",
    "analytics_off",
    "bootstrap_figure",
    "bootstrap_tab",
    "error_distribution",
    "evaluation_blueprint",
    "log_active_rounds",
    "log_bootstrap",
    "log_evaluation",
    "log_model",
    "log_plan",
    "log_plan_scene",
    "log_trial",
    "log_trial_mcap",
    "log_trials",
    "model_blueprint",
    "model_boundaries",
    "model_heatmaps",
    "pattern_figure",
    "plan_blueprint",
    "plan_map",
    "plan_scene",
    "plot_operating_characteristic",
    "plot_sampling_curves",
    "read_recording",
    "record_evaluation",
    "record_experiment",
    "record_model",
    "record_plan",
    "record_showcase",
    "record_trial",
    "rounds_tab",
    "save_recording",
    "serve_web",
    "showcase_trials",
    "spawn_viewer",
    "traced_teams",
    "trial_blueprint",
    "views_dir",
    "write_figures",
]
