"""rerun logging, one `log_*` per concern, each writing to an explicit rerun.RecordingStream.

- trials: `log_trial`, `log_trials` (side by side), `log_trial_mcap` (the MCAP, imported natively)
- the learned model: `log_model` (A, b, teams per task against the learned boundary, errors)
- the plan: `log_plan` (map, routes, agents moving on `mission_time`, schedule vs thresholds)
- the evaluation: `log_evaluation` (error and fit time per case)
`save_recording(path, builder)` runs a builder against a stream saved atomically as .rrd; the
`*_blueprint` functions give each recording a useful first layout. See capreq.viz_io for viewers.
"""

from __future__ import annotations

from capreq.viz_eval import evaluation_blueprint, log_evaluation
from capreq.viz_io import (
    WebViewer,
    read_recording,
    save_recording,
    serve_web,
    spawn_viewer,
)
from capreq.viz_model import log_model, model_blueprint
from capreq.viz_plan import PlanScene, log_plan, log_plan_scene, plan_blueprint, plan_scene
from capreq.viz_trial import log_trial, log_trial_mcap, log_trials, trial_blueprint

__all__ = [
    "PlanScene",
    "WebViewer",
    "evaluation_blueprint",
    "log_evaluation",
    "log_model",
    "log_plan",
    "log_plan_scene",
    "log_trial",
    "log_trial_mcap",
    "log_trials",
    "model_blueprint",
    "plan_blueprint",
    "plan_scene",
    "read_recording",
    "save_recording",
    "serve_web",
    "spawn_viewer",
    "trial_blueprint",
]
