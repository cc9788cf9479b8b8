"""The end-of-run summary and the tables a run publishes (Prefect UI artifacts)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import pandas as pd


def artifact_key(experiment: str, what: str) -> str:
    """A Prefect artifact key (lowercase letters, digits, dashes) for one experiment's table."""
    text = f"{experiment}-{what}".lower()
    return "".join(c if c.isalnum() else "-" for c in text).strip("-")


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
