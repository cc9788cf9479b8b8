"""Whether an experiment's derived artifacts were made from the artifacts now on disk.

Each stage's provenance (``provenance/<stage>.json``, `capreq.pipeline.record_provenance`) holds the
digests of what its artifacts were made from. A stage is stale when one of those inputs has changed
on disk since: a model learned from trials that `capreq import-trials --force` has replaced since,
a plan made with a model learned again since. `require_fresh` is the one check every command that
reads a derived artifact runs (`capreq allocate`, `execute`, `export`, `view`, `figures`); `capreq
doctor` reports every stale stage with `stale_stages`.

A stage without a record, or whose artifacts were rewritten by something that records nothing (a
hand edit, an older capreq), has no known provenance and is never called stale.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from capreq.artifacts import ARTIFACTS
from capreq.errors import DataError
from capreq.pipeline._digests import artifact_digest, current_digests, provenance_path
from capreq.pipeline._stages import STAGE_SPECS, STAGES, artifact_path, producer, stage_spec


class StaleArtifactError(DataError):
    """A derived artifact was made from inputs that changed since (the message names the stage to rerun)."""


@dataclass(frozen=True)
class StaleStage:
    """A stage whose artifacts were made from inputs that have changed on disk since.

    Attributes
    ----------
    stage : str
        The stage to rerun (with every stage after it).
    changed : tuple of str
        Its inputs (artifact names) whose digest differs from the one it recorded.
    made_by : str
        The command that wrote the stage's artifacts ("capreq run", "capreq casestudy", ...).
    changed_by : str
        The command that wrote the first changed input since, "" when not recorded.
    """

    stage: str
    changed: tuple[str, ...]
    made_by: str
    changed_by: str = ""


def read_provenance(exp_dir: str | Path, stage: str) -> dict[str, Any] | None:
    """A stage's provenance record, or None when there is none or it does not parse as one."""
    path = provenance_path(exp_dir, stage)
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or not all(
        isinstance(record.get(key), dict) for key in ("inputs", "outputs")
    ):
        return None
    return record


def describes_disk(exp_dir: str | Path, record: dict[str, Any]) -> bool:
    """Whether the artifacts a provenance record names are the ones on disk now."""
    outputs = record["outputs"]
    return bool(outputs) and current_digests(exp_dir, outputs) == outputs


def upstream_stages(artifacts: Iterable[str]) -> list[str]:
    """The stages that make `artifacts`, and every stage whose artifacts those read, in pipeline order.

    Examples
    --------
    >>> upstream_stages(["model"])
    ['sample', 'simulate', 'label', 'learn']
    >>> upstream_stages(["plan"])
    ['sample', 'simulate', 'label', 'learn', 'allocate']
    """
    needed: set[str] = set()
    todo = [producer(name) for name in artifacts]
    while todo:
        stage = todo.pop()
        if stage not in needed:
            needed.add(stage)
            todo.extend(producer(name) for name in stage_spec(stage).reads)
    return [stage for stage in STAGES if stage in needed]


def stale_stages(exp_dir: str | Path, artifacts: Iterable[str] | None = None) -> list[StaleStage]:
    """The stages behind `artifacts` whose recorded inputs differ from the files on disk, earliest first.

    Parameters
    ----------
    exp_dir : str or Path
        The experiment's folder.
    artifacts : iterable of str, optional
        The artifacts a command is about to read ("model", "plan", ...); default: every artifact.

    Returns
    -------
    list of StaleStage
        Empty when every recorded stage behind them is fresh (or none is recorded); the first
        entry is the stage to rerun from.

    Examples
    --------
    >>> import tempfile
    >>> from capreq.pipeline import record_provenance
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     folder = Path(tmp)
    ...     _ = (folder / "trials.parquet").write_bytes(b"the rig's first trials")
    ...     _ = (folder / "labels.parquet").write_bytes(b"labels of the first trials")
    ...     _ = record_provenance(folder, "label", by="capreq import-trials --learn")
    ...     fresh = stale_stages(folder, ["labels"])
    ...     _ = (folder / "trials.parquet").write_bytes(b"trials imported again")
    ...     _ = record_provenance(folder, "simulate", by="capreq import-trials", inputs={})
    ...     stale = stale_stages(folder, ["labels"])
    >>> fresh, stale  # doctest: +NORMALIZE_WHITESPACE
    ([], [StaleStage(stage='label', changed=('trials',), made_by='capreq import-trials --learn',
                     changed_by='capreq import-trials')])
    """
    chosen = list(ARTIFACTS) if artifacts is None else list(artifacts)
    out = []
    for stage in upstream_stages(chosen):
        record = read_provenance(exp_dir, stage)
        if record is None or not describes_disk(exp_dir, record):
            continue
        changed = tuple(
            name
            for name, digest in record["inputs"].items()
            if name in ARTIFACTS and artifact_digest(artifact_path(exp_dir, name)) != digest
        )
        if changed:
            out.append(StaleStage(stage, changed, str(record.get("by", "?")), _writer(exp_dir, changed[0])))
    return out


def _writer(exp_dir: str | Path, artifact: str) -> str:
    """The command that wrote an artifact as it is on disk, "" when not recorded."""
    record = read_provenance(exp_dir, producer(artifact))
    if record is None or not describes_disk(exp_dir, record):
        return ""
    return str(record.get("by", ""))


def stale_message(
    exp_dir: str | Path, artifacts: Iterable[str], stale: list[StaleStage], config: str = "CONFIG"
) -> str:
    """One line: which artifact is stale, what changed since (and who changed it), what to rerun.

    Examples
    --------
    >>> stale = [StaleStage("label", ("trials",), "capreq run", "capreq import-trials")]
    >>> stale_message("data/rig", ["model"], stale, "rig.yaml")  # doctest: +NORMALIZE_WHITESPACE
    'data/rig/model.json is stale: it was made from an earlier trials.parquet (capreq import-trials
     has replaced it since); rerun from the label stage: capreq run rig.yaml --from label'
    """
    first = stale[0]
    chosen = list(artifacts)
    # the artifact behind which the stage to rerun is (a figure reads the model and the plan)
    named = next((name for name in chosen if first.stage in upstream_stages([name])), chosen[0])
    names = str(artifact_path(exp_dir, named))
    changed = ", ".join(ARTIFACTS[name] for name in first.changed)
    by = f" ({first.changed_by} has replaced it since)" if first.changed_by else " (changed since)"
    return (
        f"{names} is stale: it was made from an earlier {changed}{by}; rerun from the {first.stage} "
        f"stage: capreq run {config} --from {first.stage}"
    )


def require_fresh(
    exp_dir: str | Path, artifacts: Iterable[str], *, allow_stale: bool = False, config: str = "CONFIG"
) -> str | None:
    """Refuse derived artifacts made from inputs that have changed since; the check of every command.

    Parameters
    ----------
    exp_dir : str or Path
        The experiment's folder.
    artifacts : iterable of str
        What the command reads ("model"; "model", "plan" for a plan's view, ...).
    allow_stale : bool, default False
        Return the warning instead of raising (the commands' ``--allow-stale``).
    config : str, default "CONFIG"
        The config as the user gave it, for the command the message suggests.

    Returns
    -------
    str or None
        None when fresh (or nothing is recorded); with `allow_stale`, the warning to print.

    Raises
    ------
    StaleArtifactError
        When a stage behind `artifacts` is stale and `allow_stale` is False; the message names
        the artifact, the input that changed and the stage to rerun.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:  # nothing recorded: nothing to refuse
    ...     require_fresh(tmp, ["model"]) is None
    True
    """
    chosen = list(artifacts)
    stale = stale_stages(exp_dir, chosen)
    if not stale:
        return None
    message = stale_message(exp_dir, chosen, stale, config)
    if allow_stale:
        return f"warning: {message} (used as it is: --allow-stale)"
    raise StaleArtifactError(f"{message}; or pass --allow-stale to use it as it is")


def recorded_stages(exp_dir: str | Path) -> list[tuple[str, dict[str, Any] | None]]:
    """Each stage with its provenance record (None when it has none), in pipeline order."""
    return [(spec.name, read_provenance(exp_dir, spec.name)) for spec in STAGE_SPECS]
