"""`capreq doctor`: check an experiment folder (artifacts open, digests match, fresh, no leftovers).

The checks are plain functions (`check_experiment` returns the rows the command prints), so a
notebook can run them too. Nothing here writes: the doctor only reads and reports. The library
loads when the command runs (it imports it inside), so `capreq --help` stays light (no pandas).
"""

from __future__ import annotations

import base64
import io
import json
import pickle
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import typer

from capreq.artifacts import (
    ARTIFACTS,
    CACHE_DIR,
    TRACES_DIR,
    TRIAL_ROWS_DIR,
    TRIALS_SOURCE_FILE,
    artifact_path,
)
from capreq.commands._options import SET_OPTION, load_with_overrides
from capreq.errors import CapreqError, ConfigError

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
MCAP_MAGIC = b"\x89MCAP0\r\n"  # an MCAP file starts and ends with it; a truncated one lacks the end
OK, PROBLEM, ABSENT, UNKNOWN = "ok", "PROBLEM", "not made", "unknown"


@dataclass(frozen=True)
class DoctorRow:
    """One line of the doctor's table: which check, on what, its status and the detail."""

    check: str
    target: str
    status: str  # "ok", "PROBLEM", "not made" or "unknown" (a provenance no longer known)
    detail: str = ""


class _PlainUnpickler(pickle.Unpickler):
    """Unpickles plain data only (dicts, lists, strings, numbers): a cache record loads no code."""

    def find_class(self, module: str, name: str) -> Any:
        """Refuse every global, so a crafted record cannot run anything."""
        raise pickle.UnpicklingError(f"refusing to load {module}.{name} from a cache record")


def check_experiment(exp_dir: Path, config: str = "CONFIG") -> list[DoctorRow]:
    """Every check of an experiment folder, in order: artifacts, cache digests, freshness, leftovers, source.

    Parameters
    ----------
    exp_dir : Path
        The experiment's folder (``data_dir / experiment``).
    config : str, default "CONFIG"
        Its config as the user named it, for the command a stale stage's row suggests.

    Returns
    -------
    list of DoctorRow
        One row per artifact, per stage with a cache record, per stage with a provenance record
        (fresh, or stale: made from inputs that changed since), for temporaries and for the trials'
        source; a row's status is "ok", "PROBLEM", "not made" (an artifact no stage wrote yet) or
        "unknown" (a stage's artifacts rewritten by something that records nothing).

    Raises
    ------
    ConfigError
        When `exp_dir` is not a folder holding any artifact.

    Examples
    --------
    >>> import tempfile
    >>> from capreq.io import write_json
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     _ = write_json({"A": [[1.0]]}, Path(tmp) / "model.json")
    ...     _ = (Path(tmp) / ".labels.parquet.0a1b2c.tmp").write_bytes(b"half")
    ...     rows = [r for r in check_experiment(Path(tmp)) if r.status != "not made"]
    >>> [(r.check, r.target, r.status) for r in rows]
    [('opens', 'model.json', 'ok'), ('temporaries', '.labels.parquet.0a1b2c.tmp', 'PROBLEM')]
    """

    if not exp_dir.is_dir() or not any((exp_dir / rel.rstrip("/")).exists() for rel in ARTIFACTS.values()):
        raise ConfigError(
            f"{exp_dir}: not an experiment folder (none of {sorted(ARTIFACTS.values())} is there)"
        )
    rows = [_opens(exp_dir, name, rel) for name, rel in ARTIFACTS.items()]
    rows += _extra_logs(exp_dir)
    rows += _cache_rows(exp_dir)
    rows += _freshness_rows(exp_dir, config)
    rows += _temporaries(exp_dir)
    rows.append(_trials_source(exp_dir))
    return rows


def _opens(exp_dir: Path, name: str, rel: str) -> DoctorRow:
    """Whether one artifact opens: parquet footers, JSON, PNG headers, non-empty recordings."""
    path = exp_dir / rel.rstrip("/")
    if not path.exists():
        return DoctorRow("opens", rel, ABSENT)
    try:
        if path.suffix == ".parquet":
            import pyarrow.parquet as pq

            rows = pq.ParquetFile(path).metadata.num_rows
            return DoctorRow("opens", rel, OK, f"{rows} rows")
        if path.suffix == ".json":
            json.loads(path.read_text())
            return DoctorRow("opens", rel, OK)
        files = sorted(p for p in path.iterdir() if p.is_file() and not p.name.startswith("."))
        bad = [
            p.name
            for p in files
            if p.stat().st_size == 0 or (p.suffix == ".png" and not _starts(p, PNG_MAGIC))
        ]
        if bad:
            return DoctorRow("opens", rel, PROBLEM, f"empty or unreadable: {', '.join(bad[:5])}")
        return DoctorRow("opens", rel, OK, f"{len(files)} files")
    except (OSError, ValueError) as exc:  # pyarrow's ArrowInvalid is a ValueError
        return DoctorRow("opens", rel, PROBLEM, f"{type(exc).__name__}: {exc}"[:120])


def _extra_logs(exp_dir: Path) -> list[DoctorRow]:
    """The per-trial rows (trials.d/) and MCAP logs (traces/): each JSON parses, each MCAP is whole."""
    rows = []
    trial_rows = sorted((exp_dir / TRIAL_ROWS_DIR).rglob("*.json"))
    if trial_rows:
        bad = [str(p.relative_to(exp_dir)) for p in trial_rows if not _json_ok(p)]
        rows.append(_files_row("opens", f"{TRIAL_ROWS_DIR}/", len(trial_rows), bad))
    traces = sorted((exp_dir / TRACES_DIR).rglob("*.mcap"))
    if traces:
        bad = [str(p.relative_to(exp_dir)) for p in traces if not _whole_mcap(p)]
        rows.append(_files_row("opens", f"{TRACES_DIR}/", len(traces), bad))
    return rows


def _files_row(check: str, target: str, n: int, bad: list[str]) -> DoctorRow:
    """A row for a folder of many files: ok with the count, or the first bad ones."""
    if bad:
        return DoctorRow(check, target, PROBLEM, f"{len(bad)} of {n} unreadable, e.g. {', '.join(bad[:3])}")
    return DoctorRow(check, target, OK, f"{n} files")


def _cache_rows(exp_dir: Path) -> list[DoctorRow]:
    """Per stage, its newest cache record's artifact digests against the files on disk."""
    from capreq.pipeline import STAGES, stale_outputs

    newest: dict[str, tuple[float, dict[str, Any]]] = {}
    unreadable = []
    for path in sorted((exp_dir / CACHE_DIR).glob("*")):
        record = _cache_record(path)
        if record is None:
            unreadable.append(path.name)
            continue
        stage, when = str(record.get("stage")), path.stat().st_mtime
        if stage not in newest or when > newest[stage][0]:
            newest[stage] = (when, record)
    rows = (
        [DoctorRow("cache", ".cache/", PROBLEM, f"unreadable records: {', '.join(unreadable[:3])}")]
        if unreadable
        else []
    )
    for stage, (_, record) in sorted(newest.items(), key=lambda item: _stage_order(STAGES, item[0])):
        changed = stale_outputs(exp_dir, record.get("digests", {}))
        rewriter = _recorded_rewriter(exp_dir, stage) if changed else ""
        if rewriter:  # a capreq command rewrote them (and recorded it): no damage, the cache is behind
            rows.append(
                DoctorRow(
                    "digests",
                    stage,
                    OK,
                    f"rewritten by {rewriter} after the cached run (the next run remakes the stage)",
                )
            )
        elif changed:
            rows.append(
                DoctorRow(
                    "digests", stage, PROBLEM, f"changed since the stage wrote them: {', '.join(changed)}"
                )
            )
        else:
            rows.append(DoctorRow("digests", stage, OK, f"{len(record.get('digests', {}))} artifacts match"))
    return rows


def _recorded_rewriter(exp_dir: Path, stage: str) -> str:
    """The command other than a run that wrote a stage's artifacts as they are on disk ("" if none)."""
    from capreq.pipeline import STAGES, describes_disk, read_provenance

    if stage not in STAGES:
        return ""
    record = read_provenance(exp_dir, stage)
    if record is None or record.get("by") == "capreq run" or not describes_disk(exp_dir, record):
        return ""
    return str(record.get("by", ""))


def _freshness_rows(exp_dir: Path, config: str) -> list[DoctorRow]:
    """Per stage with a provenance record: made from the artifacts now on disk, or stale (what to rerun)."""
    from capreq.pipeline import describes_disk, recorded_stages, stale_stages

    stale = {entry.stage: entry for entry in stale_stages(exp_dir)}
    first = next(iter(stale.values()), None)
    rows = []
    for stage, record in recorded_stages(exp_dir):
        if record is None:
            continue
        by = str(record.get("by", "?"))
        if stage in stale:
            entry = stale[stage]
            changed = ", ".join(ARTIFACTS[name] for name in entry.changed)
            since = f" ({entry.changed_by} has replaced it since)" if entry.changed_by else ""
            rerun = f"capreq run {config} --from {first.stage}" if first is not None else ""
            detail = f"stale: {by} made them from an earlier {changed}{since}; rerun {rerun}"
            rows.append(DoctorRow("fresh", stage, PROBLEM, detail))
        elif not describes_disk(exp_dir, record):
            detail = f"its artifacts changed since {by} wrote them (by a command that records nothing)"
            rows.append(DoctorRow("fresh", stage, UNKNOWN, detail))
        else:
            inputs = [ARTIFACTS[name] for name in record["inputs"] if name in ARTIFACTS]
            made_from = ", ".join(inputs) if len(inputs) <= 3 else f"{len(inputs)} artifacts it read"
            rows.append(
                DoctorRow("fresh", stage, OK, f"{by}, from the {made_from} on disk" if inputs else by)
            )
    return rows


def _stage_order(stages: tuple[str, ...], stage: str) -> int:
    """A stage's place in the pipeline (unknown names last)."""
    return stages.index(stage) if stage in stages else len(stages)


def _cache_record(path: Path) -> dict[str, Any] | None:
    """The stage result a Prefect cache record holds ({stage, paths, digests}), or None if unreadable."""
    try:
        outer = json.loads(path.read_text())
        data = base64.b64decode(outer["result"])
        result = _PlainUnpickler(io.BytesIO(data)).load()
    except (OSError, ValueError, KeyError, TypeError, pickle.UnpicklingError, EOFError):
        return None
    return result if isinstance(result, dict) and "digests" in result else None


def _temporaries(exp_dir: Path) -> list[DoctorRow]:
    """Temporary files an interrupted atomic write left (``.name.<hex>.tmp``)."""
    leftovers = sorted(p for p in exp_dir.rglob(".*.tmp") if p.is_file())
    if not leftovers:
        return [DoctorRow("temporaries", "*.tmp", OK, "none left")]
    return [
        DoctorRow(
            "temporaries", str(p.relative_to(exp_dir)), PROBLEM, "left by an interrupted write: delete it"
        )
        for p in leftovers
    ]


def _trials_source(exp_dir: Path) -> DoctorRow:
    """Whether trials.parquet says where it came from, and still is what was recorded."""
    from capreq.io import file_digest
    from capreq.trials import describe_trials_source, read_trials_source

    trials = artifact_path(exp_dir, "trials")
    if not trials.exists():
        return DoctorRow("trials source", TRIALS_SOURCE_FILE, ABSENT)
    try:
        record = read_trials_source(exp_dir)
    except (
        CapreqError
    ) as exc:  # an unreadable record is one of the problems the doctor reports, not bad input
        return DoctorRow("trials source", TRIALS_SOURCE_FILE, PROBLEM, str(exc))
    if record is None:
        return DoctorRow(
            "trials source",
            TRIALS_SOURCE_FILE,
            PROBLEM,
            "not recorded: `capreq run CONFIG --only simulate` records it (every finished trial is reused), "
            "or import the trials again (capreq import-trials --force)",
        )
    origin = describe_trials_source(record)
    if file_digest(trials) != record.get("trials_digest"):
        return DoctorRow(
            "trials source", TRIALS_SOURCE_FILE, PROBLEM, f"{origin}, but trials.parquet changed since"
        )
    return DoctorRow("trials source", TRIALS_SOURCE_FILE, OK, origin)


def _starts(path: Path, magic: bytes) -> bool:
    """Whether a file begins with `magic`."""
    with path.open("rb") as handle:
        return handle.read(len(magic)) == magic


def _whole_mcap(path: Path) -> bool:
    """Whether an MCAP file begins and ends with the MCAP magic (a truncated one does not end with it)."""
    size = path.stat().st_size
    if size < 2 * len(MCAP_MAGIC) or not _starts(path, MCAP_MAGIC):
        return False
    with path.open("rb") as handle:
        handle.seek(size - len(MCAP_MAGIC))
        return handle.read() == MCAP_MAGIC


def _json_ok(path: Path) -> bool:
    """Whether a file parses as JSON."""
    try:
        json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    return True


def experiment_folder(target: Path, sets: list[str] | None = None) -> Path:
    """The experiment folder a doctor argument names: the folder itself, or a config's experiment_dir.

    `sets` (--set) apply to a config, e.g. ``data_dir=scratch`` to find a run made with that override.
    """
    if target.is_dir():
        if sets:
            raise typer.BadParameter(
                "applies to a config; the folder is checked as it is", param_hint="--set"
            )
        return target
    if target.suffix in (".yaml", ".yml"):
        return load_with_overrides(target, sets).experiment_dir()
    raise ConfigError(f"{target}: neither an experiment folder nor a YAML config")


def doctor_command(
    target: Path = typer.Argument(
        ..., metavar="EXPERIMENT_DIR_OR_CONFIG", help="An experiment folder (data/NAME) or its YAML config."
    ),
    sets: list[str] = SET_OPTION,
) -> None:
    """Check an experiment folder: artifacts open, digests match, stages fresh, no leftovers, source."""
    from rich.console import Console
    from rich.table import Table
    from rich.text import Text

    exp_dir = experiment_folder(target, sets)
    rows = check_experiment(exp_dir, str(target) if target.suffix in (".yaml", ".yml") else "CONFIG")
    table = Table(title=f"capreq doctor: {exp_dir}", title_justify="left")
    for column in ("check", "what", "status", "detail"):
        table.add_column(column)
    style = {OK: "green", PROBLEM: "bold red", ABSENT: "dim", UNKNOWN: "yellow"}
    for row in rows:
        # Text cells: a detail such as "requirement_mask[pick_heavy]" is printed literally
        table.add_row(
            row.check, Text(row.target), Text(row.status, style=style[row.status]), Text(row.detail)
        )
    console = Console(width=max(Console().width, 120))
    console.print(table, highlight=False)
    problems = sum(row.status == PROBLEM for row in rows)
    console.print(f"{problems} problem(s)" if problems else "everything checks out", highlight=False)
    if problems:
        raise typer.Exit(1)


# What this area adds to the command line (capreq.commands.register reads these tables).
COMMANDS: dict[str, Callable[..., None]] = {
    "doctor": doctor_command,
}
