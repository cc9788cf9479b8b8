"""A run with nothing to run: answered from the cache records alone, then recorded in Prefect's history.

`capreq run` checks every planned stage's cache record first (`tasks.cache_keys.check_cache`, no
Prefect, no server). When every stage comes from its cache with its artifacts as recorded,
`run_from_cache` writes the run's summary, history entry and log as the flow would, and hands the
Prefect record to a process of its own (`python -m flows.cached JOB`): it runs the pipeline flow
with each stage's Cached task run, the same log lines and the UI artifacts, on the project server,
while the user already has the answer. That process only reads the experiment folder.
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import time
from pathlib import Path

from capreq.artifacts import RUNS_DIR
from capreq.environment import prefect_environment
from capreq.io import write_json
from capreq.pipeline import RunPlan, RunSummary, StageRecord, main_artifact
from flows.logs import listing, outcome_line, run_log
from flows.server import ProjectServer
from flows.server_files import prefect_home, rotate_log
from tasks.cache_keys import CacheCheck

RECORDS_DIR = "capreq-records"  # in PREFECT_HOME: the runs still to record, one JSON each
RECORD_LOG = "capreq-records.log"


def nothing_to_run(plan: RunPlan, checks: dict[str, CacheCheck]) -> bool:
    """Whether every stage the run does not skip comes from its cache, artifacts as recorded."""
    active = [p.stage for p in plan.stages if p.action != "skip"]
    return all(stage in checks and checks[stage].hit for stage in active)


def run_from_cache(plan: RunPlan, checks: dict[str, CacheCheck], record: bool = True) -> RunSummary:
    """The run's summary, log and history from the cache records (call under the experiment's lock).

    With `record`, the run is then recorded in Prefect's history in the background.
    """
    exp_dir = plan.experiment_dir
    summary = plan.new_summary()
    summary.begin()
    logger = logging.getLogger("capreq.flows.cached")
    logger.setLevel(logging.INFO)  # the run log takes INFO, as the run loggers' records in a flow
    with run_log(exp_dir / RUNS_DIR / f"{summary.stamp}.log") as log_path:
        summary.log = str(log_path)
        logger.info(f"every stage comes from its cache: answered without Prefect ({plan.run_name()})")
        for stage_plan in plan.stages:
            stage = stage_plan.stage
            if stage_plan.action == "skip":
                summary.add(StageRecord(stage, "skipped", note=stage_plan.reason))
                continue
            started = time.perf_counter()
            check = checks[stage]
            logger.info(f"{stage}: reads {listing(check.inputs) or 'the config only'}")
            digests = (check.result or {}).get("digests", {})
            done = StageRecord(stage, "cached", time.perf_counter() - started, main_artifact(exp_dir, stage))
            summary.add(done)
            logger.info(outcome_line(done, digests))
        summary.finish(exp_dir)
        summary.write(exp_dir)
    if record:
        record_in_background(plan, checks, summary.stamp)
    return summary


def record_in_background(plan: RunPlan, checks: dict[str, CacheCheck], stamp: str) -> subprocess.Popen[bytes]:
    """Start the process that records the run in Prefect's history (`python -m flows.cached JOB`)."""
    home = prefect_home()
    job = home / RECORDS_DIR / f"{stamp}-{plan.config.experiment}-{os.getpid()}.json"
    write_json(
        {
            "plan": plan.model_dump(mode="json"),
            "checks": {s: {"key": c.key, "inputs": c.inputs, "result": c.result} for s, c in checks.items()},
        },
        job,
    )
    rotate_log(home / RECORD_LOG)
    with (home / RECORD_LOG).open("ab") as log:
        return subprocess.Popen(
            [sys.executable, "-m", "flows.cached", str(job)],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=log,
            start_new_session=True,  # the user's next Ctrl-C is not for it
            close_fds=True,
        )


def record(job: Path) -> None:
    """Record a run answered from the cache: the pipeline flow with its Cached task runs; drop the job."""
    document = json.loads(job.read_text())
    plan = RunPlan.model_validate(document["plan"])
    checks = {
        stage: CacheCheck(stage, c["key"], c["inputs"], c["result"])
        for stage, c in document["checks"].items()
    }
    with ProjectServer() as server:
        from flows.pipeline import recorded_pipeline  # Prefect: only in this background process

        server.wait_ready()
        recorded_pipeline(checks)(plan)
    job.unlink(missing_ok=True)


def main(argv: list[str] | None = None) -> None:
    """`python -m flows.cached JOB` (started by `capreq run`)."""
    prefect_environment()
    args = sys.argv[1:] if argv is None else argv
    record(Path(args[0]))


if __name__ == "__main__":
    main()
