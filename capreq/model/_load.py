"""An experiment's learned model read from its folder: model.json, else the long-form tables."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from capreq.artifacts import artifact_path
from capreq.errors import DataError
from capreq.model._model import CapabilityModel


def has_model(exp_dir: str | Path) -> bool:
    """Whether an experiment folder holds a learned model (model.json or its capability table)."""
    return artifact_path(exp_dir, "model").exists() or artifact_path(exp_dir, "capabilities").exists()


def load_model(exp_dir: str | Path) -> CapabilityModel:
    """The learned model of an experiment: model.json, else the capability and requirement tables.

    Parameters
    ----------
    exp_dir : str or Path
        The experiment's folder.

    Returns
    -------
    CapabilityModel

    Raises
    ------
    DataError
        When the folder holds neither model.json nor both tables.

    Examples
    --------
    >>> import tempfile
    >>> from capreq.artifacts import artifact_path
    >>> model = CapabilityModel(("scout",), ("P",), ("look",), [[1.0]], [[2.0]])
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     _ = artifact_path(tmp, "model").write_text(model.to_json())
    ...     load_model(tmp).b.tolist()
    [[2.0]]
    >>> load_model("no/such/experiment")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    capreq.errors.DataError: no/such/experiment: no learned model (...); run the learn stage first
    """
    exp_dir = Path(exp_dir)
    if artifact_path(exp_dir, "model").exists():
        return CapabilityModel.from_json(artifact_path(exp_dir, "model"))
    caps, reqs = artifact_path(exp_dir, "capabilities"), artifact_path(exp_dir, "requirements")
    if caps.exists() and reqs.exists():
        return CapabilityModel.from_tables(pd.read_parquet(caps), pd.read_parquet(reqs))
    raise DataError(
        f"{exp_dir}: no learned model (model.json or capabilities/requirements.parquet); "
        "run the learn stage first"
    )
