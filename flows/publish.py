"""Prefect UI artifacts from stage outputs: the label table, learned A and b, the plan, the evaluation."""

from __future__ import annotations

from pathlib import Path

from prefect.artifacts import create_markdown_artifact, create_table_artifact

from capreq.io import read_json, read_parquet
from capreq.pipeline import artifact_key, artifact_path, fmt_number, matrix_markdown, table_rows


def publish_stage(experiment: str, exp_dir: Path, stage: str) -> None:
    """Attach the tables a person opening the Prefect UI wants after `stage` (others publish nothing)."""
    publisher = {"learn": _learn, "allocate": _allocate, "execute": _execute}.get(stage)
    if publisher is not None:
        publisher(experiment, exp_dir)


def _learn(experiment: str, exp_dir: Path) -> None:
    """Label table (paper Table III) and the learned A and b as markdown matrices."""
    table = read_parquet(artifact_path(exp_dir, "label_table"))
    create_table_artifact(
        table_rows(table),
        key=artifact_key(experiment, "label-table"),
        description=f"{experiment}: teams, completion times, validity, model error",
    )
    caps = read_parquet(artifact_path(exp_dir, "capabilities"))
    reqs = read_parquet(artifact_path(exp_dir, "requirements"))
    text = (
        matrix_markdown(caps, "capability", "agent_type", title="A: capability per agent type")
        + "\n"
        + matrix_markdown(reqs, "capability", "task", title="b: requirement per task")
    )
    create_markdown_artifact(
        text,
        key=artifact_key(experiment, "model"),
        description=f"{experiment}: learned capabilities and requirements",
    )


def _allocate(experiment: str, exp_dir: Path) -> None:
    """The plan (teams per task) and the allocation status line."""
    report = read_json(artifact_path(exp_dir, "allocation_report"))
    plan = read_parquet(artifact_path(exp_dir, "plan"))
    create_table_artifact(
        table_rows(plan),
        key=artifact_key(experiment, "plan"),
        description=plan_description(experiment, report),
    )
    routes = read_parquet(artifact_path(exp_dir, "routes"))
    create_table_artifact(
        table_rows(routes),
        key=artifact_key(experiment, "routes"),
        description=f"{experiment}: every agent's legs with departure and arrival",
    )


def _execute(experiment: str, exp_dir: Path) -> None:
    """The executed plan: per task start, finish and whether the threshold held."""
    execution = read_parquet(artifact_path(exp_dir, "execution"))
    report = read_json(artifact_path(exp_dir, "execution_report"))
    create_table_artifact(
        table_rows(execution),
        key=artifact_key(experiment, "execution"),
        description=execution_description(experiment, report),
    )


def plan_description(experiment: str, report: dict) -> str:
    """The plan artifact's line, numbers rounded: 'x: plan (optimal, objective 1557.41, makespan 386.7 s)'."""
    return (
        f"{experiment}: plan ({report.get('status')}, objective {fmt_number(report.get('objective'), 2)}, "
        f"makespan {fmt_number(report.get('makespan'))} s)"
    )


def execution_description(experiment: str, report: dict) -> str:
    """The executed plan's line: 'x: executed plan, mission 386.7 s, 5/5 thresholds met'."""
    return (
        f"{experiment}: executed plan, mission {fmt_number(report.get('mission_s'))} s, "
        f"{report.get('n_met')}/{report.get('n_tasks')} thresholds met"
    )


def publish_evaluation(name: str, evaluation_path: str | Path, timing_markdown: str = "") -> None:
    """The computational evaluation's table (and its timing summary, when given)."""
    table = read_parquet(evaluation_path)
    create_table_artifact(
        table_rows(table, max_rows=2000),
        key=artifact_key(name, "evaluation"),
        description=f"{name}: prediction error and fit time per case, mode, seed, method",
    )
    if timing_markdown:
        create_markdown_artifact(
            timing_markdown, key=artifact_key(name, "timing"), description=f"{name}: fit times"
        )
