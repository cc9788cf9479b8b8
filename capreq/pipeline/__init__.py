"""Pipeline bookkeeping without Prefect: the stages and their artifacts, digests and cache keys,
each stage's provenance and whether it is stale, run plans (--from / --only), the run summary and
the tables a run publishes, the experiment lock and the Ctrl-C handling of the commands that write
into an experiment. docs/architecture.md has the stage/artifact table; the artifacts' names are
`capreq.artifacts` (ARTIFACTS and artifact_path are re-exported here).
"""

from __future__ import annotations

from capreq.artifacts import ARTIFACTS, artifact_path
from capreq.pipeline._digests import (
    artifact_digest,
    code_digest,
    current_digests,
    provenance_path,
    record_provenance,
    stage_config,
    stage_key_parts,
    stage_outputs,
    stale_outputs,
)
from capreq.pipeline._freshness import (
    StaleArtifactError,
    StaleStage,
    describes_disk,
    read_provenance,
    recorded_stages,
    require_fresh,
    stale_message,
    stale_stages,
    upstream_stages,
)
from capreq.pipeline._lock import LOCK_FILE, experiment_lock
from capreq.pipeline._plan import StagePlan, plan_run, team_batches
from capreq.pipeline._run import RunPlan, resolve_run, run_name
from capreq.pipeline._signals import (
    StopOnSignal,
    child_processes,
    finished_trials,
    group_children,
    interrupted,
    kill_children,
    process_running,
)
from capreq.pipeline._stages import (
    STAGE_SPECS,
    STAGES,
    StageSpec,
    main_artifact,
    missing_outputs,
    producer,
    required_inputs,
    stage_spec,
)
from capreq.pipeline._summary import (
    SUMMARY_FILE,
    RunSummary,
    StageRecord,
    artifact_key,
    fmt_number,
    headline,
    history_rows,
    matrix_markdown,
    read_history,
    table_rows,
    utc_stamp,
    write_history,
)

__all__ = [
    "ARTIFACTS",
    "LOCK_FILE",
    "STAGES",
    "STAGE_SPECS",
    "SUMMARY_FILE",
    "RunPlan",
    "RunSummary",
    "StagePlan",
    "StageRecord",
    "StageSpec",
    "StaleArtifactError",
    "StaleStage",
    "StopOnSignal",
    "artifact_digest",
    "artifact_key",
    "artifact_path",
    "child_processes",
    "code_digest",
    "current_digests",
    "describes_disk",
    "experiment_lock",
    "finished_trials",
    "fmt_number",
    "group_children",
    "headline",
    "history_rows",
    "interrupted",
    "kill_children",
    "main_artifact",
    "matrix_markdown",
    "missing_outputs",
    "plan_run",
    "process_running",
    "producer",
    "provenance_path",
    "read_history",
    "read_provenance",
    "record_provenance",
    "recorded_stages",
    "require_fresh",
    "required_inputs",
    "resolve_run",
    "run_name",
    "stage_config",
    "stage_key_parts",
    "stage_outputs",
    "stage_spec",
    "stale_message",
    "stale_outputs",
    "stale_stages",
    "table_rows",
    "team_batches",
    "upstream_stages",
    "utc_stamp",
    "write_history",
]
