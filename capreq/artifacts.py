"""Pipeline bookkeeping without Prefect: stages, their artifacts, digests, rerun plans, run summaries."""

from __future__ import annotations

import hashlib
import importlib.util
import math
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from capreq.config import ExperimentConfig, parse_config
from capreq.errors import ConfigError
from capreq.io import file_digest, object_digest

# Artifact name -> path relative to the experiment dir (DESIGN.md's table). Names ending in "/" are
# folders; their digest covers every file below them.
ARTIFACTS: dict[str, str] = {
    "teams": "teams.parquet",
    "trials": "trials.parquet",
    "labels": "labels.parquet",
    "capabilities": "capabilities.parquet",
    "requirements": "requirements.parquet",
    "model": "model.json",
    "learn_report": "learn_report.json",
    "label_table": "label_table.parquet",
    "plan": "plan.parquet",
    "routes": "routes.parquet",
    "allocation_report": "allocation_report.json",
    "execution": "execution.parquet",
    "execution_report": "execution_report.json",
    "recordings": "recordings/",
}


@dataclass(frozen=True)
class StageSpec:
    """What a stage reads and writes, which config sections and library code its result depends on."""

    name: str
    reads: tuple[str, ...]
    writes: tuple[str, ...]
    sections: tuple[str, ...]
    code: tuple[str, ...]
    needs_allocation: bool = False  # skipped when the config has no allocation section


STAGE_SPECS: tuple[StageSpec, ...] = (
    StageSpec(
        "sample",
        (),
        ("teams",),
        ("seed", "agent_types", "tasks", "sampling"),
        ("capreq.sampling", "capreq.space"),
    ),
    StageSpec(
        "simulate",
        ("teams",),
        ("trials",),
        ("seed", "agent_types", "tasks", "sim"),
        ("capreq.sim", "capreq.trace", "capreq.trace_schema"),
    ),
    StageSpec("label", ("trials",), ("labels",), ("agent_types", "tasks", "labeling"), ("capreq.label",)),
    StageSpec(
        "learn",
        ("trials", "labels"),
        ("capabilities", "requirements", "model", "learn_report", "label_table"),
        ("agent_types", "tasks", "labeling", "learning"),
        (
            "capreq.learn",
            "capreq.learn_reduce",
            "capreq.learn_cvxpy",
            "capreq.learn_stage",
            "capreq.negatives",
            "capreq.model",
            "capreq.label",
        ),
    ),
    StageSpec(
        "allocate",
        ("model",),
        ("plan", "routes", "allocation_report"),
        ("agent_types", "tasks", "sampling", "allocation"),  # sampling: the default team-size cap
        ("capreq.allocate", "capreq.scenario", "capreq.model"),
        needs_allocation=True,
    ),
    StageSpec(
        "execute",
        ("model", "plan", "routes", "allocation_report"),
        ("execution", "execution_report"),
        ("seed", "agent_types", "tasks", "sampling", "sim", "allocation"),
        ("capreq.execute", "capreq.scenario", "capreq.allocate", "capreq.sim"),
        needs_allocation=True,
    ),
    StageSpec(
        "visualize",
        ("trials", "labels", "model", "label_table", "plan", "routes", "allocation_report", "execution"),
        ("recordings",),
        ("experiment", "agent_types", "tasks", "allocation"),
        ("capreq.viz", "capreq.figures"),
    ),
)
STAGES: tuple[str, ...] = tuple(spec.name for spec in STAGE_SPECS)


def stage_spec(stage: str) -> StageSpec:
    """The spec of a stage, or a ConfigError listing the known stages."""
    for spec in STAGE_SPECS:
        if spec.name == stage:
            return spec
    raise ConfigError(f"unknown stage {stage!r}; stages: {', '.join(STAGES)}")


def artifact_path(exp_dir: str | Path, name: str) -> Path:
    """Where artifact `name` lives under an experiment dir."""
    if name not in ARTIFACTS:
        raise KeyError(f"unknown artifact {name!r}; known: {sorted(ARTIFACTS)}")
    return Path(exp_dir) / ARTIFACTS[name].rstrip("/")


def artifact_digest(path: str | Path) -> str | None:
    """Content digest of a file, or of every file under a folder; None when it does not exist."""
    path = Path(path)
    if path.is_file():
        return file_digest(path)
    if path.is_dir():
        parts = [
            (str(p.relative_to(path)), file_digest(p))
            for p in sorted(path.rglob("*"))
            if p.is_file() and not p.name.startswith(".")
        ]
        return object_digest(parts) if parts else None
    return None


def current_digests(exp_dir: str | Path, names: Iterable[str]) -> dict[str, str | None]:
    """Digest of each named artifact as it is on disk now (None: missing)."""
    return {name: artifact_digest(artifact_path(exp_dir, name)) for name in names}


def missing_outputs(exp_dir: str | Path, stage: str) -> list[str]:
    """The artifacts a stage writes that are not on disk (deleting one must rerun the stage)."""
    return [name for name in stage_spec(stage).writes if not artifact_path(exp_dir, name).exists()]


def stale_outputs(exp_dir: str | Path, recorded: Mapping[str, str | None]) -> list[str]:
    """Artifacts whose digest on disk differs from the one a (cached) stage result recorded."""
    return [
        name for name, digest in recorded.items() if artifact_digest(artifact_path(exp_dir, name)) != digest
    ]


def stage_outputs(exp_dir: str | Path, stage: str) -> dict[str, Any]:
    """What a stage task returns: its artifact paths and their content digests."""
    spec = stage_spec(stage)
    paths = {name: str(artifact_path(exp_dir, name)) for name in spec.writes}
    return {"stage": stage, "paths": paths, "digests": current_digests(exp_dir, spec.writes)}


def stage_config(config: ExperimentConfig, stage: str) -> dict[str, Any]:
    """The JSON-ready config sections a stage's result depends on (the config part of its cache key)."""
    dump = config.section_dump(*stage_spec(stage).sections)
    if stage == "sample":  # which teams to try: not the task kinds or thresholds
        dump["tasks"] = [
            {k: v for k, v in t.items() if k not in ("kind", "threshold_s")} for t in dump["tasks"]
        ]
    if stage == "simulate":
        # Trials depend on each task's kind, not on its threshold or sampling rules (the teams digest
        # covers those), and not on how many worker processes ran them.
        dump["tasks"] = [{"name": t["name"], "kind": t["kind"]} for t in dump["tasks"]]
        dump["sim"] = {k: v for k, v in dump["sim"].items() if k != "workers"}
    return dump


def code_digest(modules: Sequence[str]) -> str:
    """Digest of the source of library modules (a package: all its .py files); absent ones count too."""
    digest = hashlib.sha256()
    for name in modules:
        digest.update(name.encode())
        for source in _module_sources(name):
            digest.update(source.name.encode())
            digest.update(source.read_bytes())
    return digest.hexdigest()


def _module_sources(name: str) -> list[Path]:
    """The .py files of a module or package, found without importing it; [] when it does not exist."""
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return []
    if spec is None or spec.origin is None:
        return []
    origin = Path(spec.origin)
    if spec.submodule_search_locations:
        return sorted(origin.parent.rglob("*.py"))
    # A module's family counts too (capreq.viz covers viz_trial.py, viz_plan.py, ...): modules are
    # split by size, and a hand-kept list of the parts drifts as soon as one is added.
    return [origin, *sorted(origin.parent.glob(f"{origin.stem}_*.py"))]


def stage_key_parts(config: ExperimentConfig, stage: str) -> dict[str, Any]:
    """Config sections and library-code digest that, with input digests, key a stage's cache."""
    return {
        "stage": stage,
        "config": stage_config(config, stage),
        "code": code_digest(stage_spec(stage).code),
    }


@dataclass(frozen=True)
class StagePlan:
    """What a run does with one stage: 'cache' (rerun only if stale), 'force', or 'skip'."""

    stage: str
    action: str
    reason: str = ""


def plan_run(
    config: ExperimentConfig, from_stage: str | None = None, only: str | None = None
) -> list[StagePlan]:
    """Plan a pipeline run: `from_stage` forces it and what follows; `only` forces one stage, no later."""
    if from_stage and only:
        raise ConfigError("--from and --only exclude each other: pick one")
    for name in (from_stage, only):
        if name is not None:
            stage_spec(name)
    has_allocation = config.allocation is not None
    target = only or from_stage
    if target and stage_spec(target).needs_allocation and not has_allocation:
        raise ConfigError(f"stage {target!r} needs an `allocation` section in the config")
    plans, forcing = [], False
    for spec in STAGE_SPECS:
        forcing = forcing or spec.name == target
        if spec.needs_allocation and not has_allocation:
            plans.append(StagePlan(spec.name, "skip", "no allocation section"))
        elif only and forcing and spec.name != only:
            plans.append(StagePlan(spec.name, "skip", f"--only {only}"))
        elif forcing:
            plans.append(StagePlan(spec.name, "force", f"--{'only' if only else 'from'} {target}"))
        else:
            plans.append(StagePlan(spec.name, "cache"))
    return plans


def required_inputs(config: ExperimentConfig, stage: str) -> list[str]:
    """The artifacts `stage` reads that some stage of this config produces (others are optional)."""
    produced = {
        name
        for spec in STAGE_SPECS
        if not (spec.needs_allocation and config.allocation is None)
        for name in spec.writes
    }
    return [name for name in stage_spec(stage).reads if name in produced]


def producer(artifact: str) -> str:
    """The stage that writes an artifact."""
    for spec in STAGE_SPECS:
        if artifact in spec.writes:
            return spec.name
    raise KeyError(f"no stage writes {artifact!r}")


def artifact_key(experiment: str, what: str) -> str:
    """A Prefect artifact key (lowercase letters, digits, dashes) for one experiment's table."""
    text = f"{experiment}-{what}".lower()
    return "".join(c if c.isalnum() else "-" for c in text).strip("-")


def input_digests(outputs: Mapping[str, Mapping[str, Any]], stage: str) -> dict[str, str | None]:
    """Digests of the artifacts `stage` reads, taken from the upstream stage results seen so far."""
    known: dict[str, str | None] = {}
    for result in outputs.values():
        known.update(result.get("digests", {}))
    return {name: known.get(name) for name in stage_spec(stage).reads}


@dataclass
class StageRecord:
    """One line of the end-of-run summary."""

    stage: str
    status: str  # ran | cached | skipped | failed
    seconds: float = 0.0
    artifact: str = ""
    note: str = ""


@dataclass
class RunSummary:
    """Collects StageRecords while a pipeline runs."""

    records: list[StageRecord] = field(default_factory=list)
    started: float = field(default_factory=time.perf_counter)

    def add(self, record: StageRecord) -> None:
        """Append one stage's record."""
        self.records.append(record)

    def rows(self) -> list[dict[str, Any]]:
        """The records as plain dicts (table rows)."""
        return [vars(r).copy() for r in self.records]

    def total_seconds(self) -> float:
        """Wall time since the summary started."""
        return time.perf_counter() - self.started


def main_artifact(exp_dir: str | Path, stage: str) -> str:
    """The artifact path shown for a stage in summaries (its first output)."""
    return str(artifact_path(exp_dir, stage_spec(stage).writes[0]))


def team_batches(teams: pd.DataFrame, n_batches: int) -> list[pd.DataFrame]:
    """Split the team rows into at most n_batches coarse, deterministic, cost-balanced batches."""
    n = max(1, min(n_batches, len(teams)))
    # Interleave rows so every batch gets a share of each task (tasks differ a lot in trial cost).
    return [teams.iloc[i::n].reset_index(drop=True) for i in range(n) if len(teams.iloc[i::n])]


def result_from_report(report: Mapping[str, Any]) -> Any:
    """The AllocationResult that allocation_report.json was written from (by AllocationResult.to_dict)."""
    import dataclasses

    import numpy as np

    from capreq.allocate import AllocationResult

    names = {f.name for f in dataclasses.fields(AllocationResult)}
    data = {k: v for k, v in report.items() if k in names}
    for key in ("objective", "bound", "gap", "makespan", "energy"):
        if key in data:
            data[key] = float("nan") if data[key] is None else float(data[key])
    data["teams"] = np.asarray(data.get("teams", []), dtype=int)
    data["routes"] = [(int(k), [int(n) for n in path]) for k, path in data.get("routes", [])]
    data["start_times"] = np.array(
        [np.nan if t is None else t for t in data.get("start_times", [])], dtype=float
    )
    return AllocationResult(**data)


def showcase_trials(
    trials: pd.DataFrame, teams_per_task: int = 1, max_trials: int = 3
) -> list[tuple[str, list[str]]]:
    """Trials worth a recording: per task the first teams that have traces -> (entity prefix, traces)."""
    if "trace" not in trials.columns:
        return []
    logged = trials[trials["trace"].astype(str) != ""]
    picks = []
    for task, rows in logged.groupby("task", sort=False):
        for team, team_rows in list(rows.groupby("team_id", sort=False))[:teams_per_task]:
            traces = team_rows["trace"].astype(str).tolist()[:max_trials]
            picks.append((f"trials/{task}/{team}", traces))
    return picks


def table_rows(df: pd.DataFrame, max_rows: int = 500) -> list[dict[str, Any]]:
    """DataFrame rows as JSON-safe dicts (NaN -> None, numpy -> python) for a Prefect table artifact."""
    rows = []
    for record in df.head(max_rows).to_dict(orient="records"):
        rows.append({str(k): _plain(v) for k, v in record.items()})
    return rows


def _plain(value: Any) -> Any:
    """A JSON-safe python scalar."""
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def matrix_markdown(
    long: pd.DataFrame, index: str, columns: str, values: str = "value", title: str = "", digits: int = 3
) -> str:
    """A long table (e.g. capability, agent_type, value) as a markdown matrix."""
    wide = long.pivot_table(index=index, columns=columns, values=values, aggfunc="first", sort=False)
    header = [index, *map(str, wide.columns)]
    lines = [f"### {title}", ""] if title else []
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, row in wide.iterrows():
        cells = ["" if pd.isna(v) else f"{v:.{digits}f}" for v in row]
        lines.append("| " + " | ".join([str(name), *cells]) + " |")
    return "\n".join(lines) + "\n"


def parse_assignments(pairs: Sequence[str]) -> dict[str, Any]:
    """CLI `--set key=value` pairs -> {dotted key: YAML-typed value}."""
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set {pair!r}: expected key=value, e.g. learning.alpha_a=0.5")
        try:
            out[key.strip()] = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ConfigError(f"--set {pair!r}: value is not valid YAML: {exc}") from exc
    return out


def apply_overrides(config: ExperimentConfig, overrides: Mapping[str, Any] | None) -> ExperimentConfig:
    """A copy of `config` with dotted overrides set, validated again (errors name the field)."""
    if not overrides:
        return config
    raw = config.model_dump(mode="json")
    for dotted, value in overrides.items():
        *parents, leaf = dotted.split(".")
        node = raw
        for key in parents:
            if node.get(key) is None:
                node[key] = {}  # an unset optional section (e.g. allocation) starts empty
            if not isinstance(node[key], dict):
                raise ConfigError(f"override {dotted}: {key} is not a section")
            node = node[key]
        node[leaf] = value
    return parse_config(raw, source="overrides")


def absolute_data_dir(config: ExperimentConfig, base: str | Path) -> ExperimentConfig:
    """A copy of `config` whose data_dir is absolute (resolved against `base` when relative)."""
    data_dir = Path(config.data_dir)
    if data_dir.is_absolute():
        return config
    return config.model_copy(update={"data_dir": (Path(base) / data_dir).resolve()})
