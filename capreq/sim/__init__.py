"""The stochastic 2-D multi-robot trial simulator, and the sweep that runs every trial of the teams.

`simulate_trial` runs one seeded trial; `run_sweep` runs the simulate stage across processes,
resumable after a kill; a user's own evaluator (`sim.evaluator`) can replace the simulator. The
simulator knows nothing of learning or planning: it writes trials (capreq.trials). See docs/trials.md.
"""

from __future__ import annotations

from capreq.sim._engine import simulate_trial
from capreq.sim._evaluators import CommandEvaluator, Evaluator, EvaluatorError, load_evaluator
from capreq.sim._preflight import check_simulation
from capreq.sim._sweep import (
    TRIAL_COLUMNS,
    Progress,
    run_sweep,
    sim_digest,
    trials_frame,
    validate_teams,
)
from capreq.sim._worker import CRASH_PREFIX, trial_seed
from capreq.sim._world import can_lift

__all__ = [
    "CRASH_PREFIX",
    "TRIAL_COLUMNS",
    "CommandEvaluator",
    "Evaluator",
    "EvaluatorError",
    "Progress",
    "can_lift",
    "check_simulation",
    "load_evaluator",
    "run_sweep",
    "sim_digest",
    "simulate_trial",
    "trial_seed",
    "trials_frame",
    "validate_teams",
]
