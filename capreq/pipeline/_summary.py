"""The end-of-run summary, the run history (one JSON per run) and the tables a run publishes."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd

from capreq.artifacts import RUNS_DIR, SUMMARY_FILE, artifact_path
from capreq.io import read_json, write_json


def artifact_key(experiment: str, what: str) -> str:
    """A Prefect artifact key (lowercase letters, digits, dashes) for one experiment's table."""
    text = f"{experiment}-{what}".lower()
    return "".join(c if c.isalnum() else "-" for c in text).strip("-")


@dataclass
class StageRecord:
    """One line of the end-of-run summary."""

    stage: str
    status: str  # ran | cached | skipped | failed | interrupted
    seconds: float = 0.0
    artifact: str = ""
    note: str = ""


@dataclass
class RunSummary:
    """What one pipeline run did: filled stage by stage while it runs, written to disk when it ends.

    The flow fills it (`begin`, `add`, `finish`) and writes it (`write`: run_summary.json and the
    history's runs/<stamp>.json, the keys of `to_json`). `capreq run` prints the same object; the
    last five fields are what only the console knows (where the artifacts are, which config it was
    given, whether the run was stopped and why), so they are never written.
    """

    records: list[StageRecord] = field(default_factory=list)
    started: float = field(default_factory=time.perf_counter)
    experiment: str = ""
    from_stage: str | None = None
    only: str | None = None
    overrides: dict[str, Any] = field(default_factory=dict)
    stamp: str = ""  # the UTC start, the run's name in the history; "" until the flow begins
    log: str = ""  # runs/<stamp>.log
    headline: dict[str, Any] = field(default_factory=dict)  # the numbers runs are compared by
    runner: str = ""  # what ran a fanned-out simulate ("" when simulate did not run)
    total_s: float = 0.0  # the flow's wall time, set by `finish`
    experiment_dir: Path | None = None
    config_path: Path | None = None
    views_find_it: bool = True  # whether `capreq view -c CONFIG` finds this run's artifacts
    interrupted: bool = False
    error: str = ""  # the failure or the interrupted line, as `capreq run` prints it

    def add(self, record: StageRecord) -> None:
        """Append one stage's record."""
        self.records.append(record)

    def rows(self) -> list[dict[str, Any]]:
        """The records as plain dicts (table rows)."""
        return [vars(r).copy() for r in self.records]

    def total_seconds(self) -> float:
        """Wall time since the summary started."""
        return time.perf_counter() - self.started

    def begin(self, stamp: str | None = None) -> None:
        """The run starts now: its stamp (the UTC start) and the clock of `total_s`."""
        self.stamp = stamp or utc_stamp()
        self.started = time.perf_counter()

    def done_stages(self) -> set[str]:
        """The stages that ran or came from cache (whose reports are this run's results)."""
        return {r.stage for r in self.records if r.status in ("ran", "cached")}

    def finish(self, exp_dir: str | Path) -> None:
        """The run ends: its wall time and the headline numbers of the stages it went through."""
        self.total_s = self.total_seconds()
        self.headline = headline(exp_dir, self.done_stages())

    def to_json(self) -> dict[str, Any]:
        """What run_summary.json and runs/<stamp>.json hold (`runner` only after simulate ran).

        Examples
        --------
        >>> summary = RunSummary(experiment="tiny", stamp="20261216T183012Z")
        >>> summary.add(StageRecord("sample", "cached", 0.1, "data/tiny/teams.parquet"))
        >>> sorted(summary.to_json())  # doctest: +NORMALIZE_WHITESPACE
        ['experiment', 'from_stage', 'headline', 'log', 'only', 'overrides', 'stages', 'stamp',
         'started_utc', 'total_s']
        """
        out: dict[str, Any] = {
            "stages": self.rows(),
            "total_s": self.total_s,
            "experiment": self.experiment,
            "from_stage": self.from_stage,
            "only": self.only,
            "overrides": dict(self.overrides),
            "stamp": self.stamp,
            "started_utc": self.stamp,
            "log": self.log,
            "headline": self.headline,
        }
        if self.runner:
            out["runner"] = self.runner
        return out

    def write(self, exp_dir: str | Path) -> Path:
        """Write run_summary.json atomically and keep a copy in the run history (runs/<stamp>.json)."""
        document = self.to_json()
        write_history(exp_dir, document)
        return write_json(document, Path(exp_dir) / SUMMARY_FILE)


def table_rows(df: pd.DataFrame, max_rows: int = 500, digits: int = 4) -> list[dict[str, Any]]:
    """DataFrame rows as JSON-safe dicts (NaN -> None, numpy -> python, floats rounded to `digits`).

    Examples
    --------
    >>> table_rows(pd.DataFrame({"task": ["pick"], "start_s": [386.68239924883693]}))
    [{'task': 'pick', 'start_s': 386.6824}]
    """
    rows = []
    for record in df.head(max_rows).to_dict(orient="records"):
        rows.append({str(k): _plain(v, digits) for k, v in record.items()})
    return rows


def _plain(value: Any, digits: int = 4) -> Any:
    """A JSON-safe python scalar (a float rounded: the UI prints every digit it gets)."""
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float):
        return round(value, digits) if math.isfinite(value) else None
    return value


def fmt_number(value: Any, digits: int = 1) -> str:
    """A report number for a sentence: fixed decimals, '-' when missing.

    Examples
    --------
    >>> fmt_number(386.68239924883693), fmt_number(None), fmt_number(1557.4149, 2)
    ('386.7', '-', '1557.41')
    """
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{float(value):.{digits}f}"


def utc_stamp(now: datetime | None = None) -> str:
    """A run's name in the history: its UTC start, e.g. '20261216T183012Z'."""
    return (now or datetime.now(UTC)).strftime("%Y%m%dT%H%M%SZ")


def headline(exp_dir: str | Path, stages: set[str]) -> dict[str, Any]:
    """The numbers two runs are compared by, from the reports of the stages this run went through.

    Parameters
    ----------
    exp_dir : path
        The experiment folder.
    stages : set of str
        The stages that ran or came from cache in this run (a skipped stage's old report is not
        this run's result).

    Returns
    -------
    dict
        Some of: labels, valid, training_error (learn), plan_status, objective, makespan_s
        (allocate), mission_s, met (execute, as 'n/m').
    """
    exp_dir = Path(exp_dir)
    out: dict[str, Any] = {}
    reports = {"learn": "learn_report", "allocate": "allocation_report", "execute": "execution_report"}
    found = {}
    for stage, name in reports.items():
        path = artifact_path(exp_dir, name)
        if stage in stages and path.exists():
            try:
                found[stage] = read_json(path)
            except (OSError, ValueError):  # a torn report: the summary is still written without it
                continue
    if "learn" in found:
        learned = found["learn"]
        out.update(
            labels=learned.get("n_labels"),
            valid=learned.get("n_valid"),
            training_error=learned.get("training_error"),
        )
    if "allocate" in found:
        plan = found["allocate"]
        out.update(
            plan_status=plan.get("status"), objective=plan.get("objective"), makespan_s=plan.get("makespan")
        )
    if "execute" in found:
        run = found["execute"]
        out.update(mission_s=run.get("mission_s"), met=f"{run.get('n_met')}/{run.get('n_tasks')}")
    return out


def write_history(exp_dir: str | Path, summary: dict[str, Any]) -> Path:
    """Keep one run's summary as runs/<stamp>.json (a second run in the same second gets '-2', ...)."""
    folder = Path(exp_dir) / RUNS_DIR
    stamp = str(summary.get("stamp") or utc_stamp())
    path, n = folder / f"{stamp}.json", 1
    while path.exists():
        n += 1
        path = folder / f"{stamp}-{n}.json"
    return write_json(summary, path)


def read_history(exp_dir: str | Path) -> list[dict[str, Any]]:
    """Every kept run summary of an experiment, oldest first (each with its file as 'path')."""
    folder = Path(exp_dir) / RUNS_DIR
    runs = []
    for path in sorted(folder.glob("*.json")):
        try:
            runs.append({**read_json(path), "path": str(path)})
        except (OSError, ValueError):
            continue  # a torn file from a killed run: the others still list
    return sorted(runs, key=lambda r: (str(r.get("started_utc", "")), r["path"]))


def history_rows(runs: list[dict[str, Any]]) -> list[dict[str, str]]:
    """One printable row per run: when, flags, overrides, outcome and the headline numbers.

    Examples
    --------
    >>> run = {"stamp": "20261216T183012Z", "overrides": {"learning.alpha_a": 0.5}, "total_s": 12.34,
    ...        "stages": [{"stage": "learn", "status": "ran"}], "headline": {"objective": 1557.41493}}
    >>> row = history_rows([run])[0]
    >>> row["settings"], row["status"], row["ran"], row["objective"], row["time"]
    ('--set learning.alpha_a=0.5', 'ok', 'learn', '1557.41', '12.3 s')
    """
    rows = []
    for run in runs:
        head = run.get("headline") or {}
        flags = [f"--from {run['from_stage']}" if run.get("from_stage") else ""]
        flags.append(f"--only {run['only']}" if run.get("only") else "")
        flags += [f"--set {k}={v}" for k, v in (run.get("overrides") or {}).items()]
        statuses = [r.get("status") for r in run.get("stages", [])]
        status = next((s for s in ("interrupted", "failed") if s in statuses), "ok")
        error = head.get("training_error")
        rows.append(
            {
                "run": str(run.get("stamp", Path(run.get("path", "?")).stem)),
                "settings": " ".join(f for f in flags if f),
                "status": status,
                "ran": ",".join(r["stage"] for r in run.get("stages", []) if r.get("status") == "ran"),
                "time": f"{fmt_number(run.get('total_s'))} s",
                "error": "-" if error is None else f"{100 * float(error):.1f}%",
                "objective": fmt_number(head.get("objective"), 2),
                "makespan": fmt_number(head.get("makespan_s")),
                "mission": fmt_number(head.get("mission_s")),
                "met": str(head.get("met", "-")),
            }
        )
    return rows


def matrix_markdown(
    long: pd.DataFrame, index: str, columns: str, *, values: str = "value", title: str = "", digits: int = 3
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
