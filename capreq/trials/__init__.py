"""Trials as data: the teams to try, one trial's record and its MCAP log, validity labels, imports.

Nothing here knows the simulator: simulated trials (capreq.sim) and a real rig's trials
(`import_trials`) become the same tables and are labelled by the same rule; `trials_source.json`
records which it was, so imported trials are never simulated over. See docs/trials.md.
"""

from __future__ import annotations

from capreq.trials._import import append_trials, import_trials, read_table
from capreq.trials._labels import (
    label_table,
    label_trials,
    normalise_trials,
    repeated_trial,
    replay_sequential,
    task_thresholds,
)
from capreq.trials._record import Block, TrialEvent, TrialRecord
from capreq.trials._rules import required_successes, success_lower_bound
from capreq.trials._sampling import sample_teams, space_sizes, task_space
from capreq.trials._sequential import (
    SEQUENTIAL_MODES,
    StoppingRule,
    operating_characteristic,
    sequential_decision,
)
from capreq.trials._source import (
    describe_trials_source,
    kept_imported_trials,
    read_trials_source,
    record_trials_source,
    refuse_imported,
    trials_origins,
)

__all__ = [
    "SEQUENTIAL_MODES",
    "Block",
    "StoppingRule",
    "TrialEvent",
    "TrialRecord",
    "append_trials",
    "describe_trials_source",
    "import_trials",
    "kept_imported_trials",
    "label_table",
    "label_trials",
    "normalise_trials",
    "operating_characteristic",
    "read_table",
    "read_trials_source",
    "record_trials_source",
    "refuse_imported",
    "repeated_trial",
    "replay_sequential",
    "required_successes",
    "sample_teams",
    "sequential_decision",
    "space_sizes",
    "success_lower_bound",
    "task_space",
    "task_thresholds",
    "trials_origins",
]
