"""Whole experiments without Prefect: the case study, threshold calibration, the paper's
computational evaluation on synthetic cases, and the execution of a plan in the simulator.
"""

from __future__ import annotations

from capreq.experiment._calibrate import Calibration, calibrate
from capreq.experiment._casestudy import CaseStudy, run_case_study, sample_and_simulate
from capreq.experiment._evaluate import (
    METHODS,
    MODES,
    PRESETS,
    case_data,
    error_markdown,
    evaluate,
    run_evaluation,
    timing_markdown,
)
from capreq.experiment._execute import (
    execute_plan,
    execute_seeds,
    execution_seeds,
    rate_table,
    wilson_interval,
)
from capreq.experiment._learned import Learned, label_and_learn, learn_from_trials, write_learned
from capreq.experiment._plans import config_policy, experiment_inputs, plan_with_policy, policy_inputs
from capreq.experiment._propose import PROPOSAL_COLUMNS, propose_trials
from capreq.experiment._sampling import run_sampling_evaluation, sampling_curves, sampling_markdown
from capreq.experiment._shaped import make_shaped_truth
from capreq.experiment._story import matrix_tables, story_checks
from capreq.experiment._synthetic import CASES, CaseSpec, GroundTruth, flip_pattern, make_ground_truth

__all__ = [
    "CASES",
    "METHODS",
    "MODES",
    "PRESETS",
    "PROPOSAL_COLUMNS",
    "Calibration",
    "CaseSpec",
    "CaseStudy",
    "GroundTruth",
    "Learned",
    "calibrate",
    "case_data",
    "config_policy",
    "error_markdown",
    "evaluate",
    "execute_plan",
    "execute_seeds",
    "execution_seeds",
    "experiment_inputs",
    "flip_pattern",
    "label_and_learn",
    "learn_from_trials",
    "make_ground_truth",
    "make_shaped_truth",
    "matrix_tables",
    "plan_with_policy",
    "policy_inputs",
    "propose_trials",
    "rate_table",
    "run_case_study",
    "run_evaluation",
    "run_sampling_evaluation",
    "sample_and_simulate",
    "sampling_curves",
    "sampling_markdown",
    "story_checks",
    "timing_markdown",
    "wilson_interval",
    "write_learned",
]
