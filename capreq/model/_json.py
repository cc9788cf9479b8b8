"""model.json read back: the checks of its fields and the reading of its text.

`CapabilityModel.from_dict` and `from_json` call these; each bad field is a DataError naming the
source and the field, before the model's own checks of shapes and names run.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from capreq.errors import DataError
from capreq.model._features import DEFAULT_TOL, FEATURES

# CapabilityModel's constructor arguments, in order: agent_types, capabilities, tasks, A, b, tol,
# meta, levels
ModelFields = tuple[
    tuple[str, ...], tuple[str, ...], tuple[str, ...], np.ndarray, np.ndarray, float, dict, np.ndarray | None
]


def model_fields(data: object, source: str) -> ModelFields:
    """The arguments of a CapabilityModel that a model.json object holds, checked field by field.

    Parameters
    ----------
    data : object
        The decoded JSON (a dict as `CapabilityModel.to_dict` writes it).
    source : str
        What the errors name (the file, or "capability model JSON").

    Returns
    -------
    ModelFields
        agent_types, capabilities, tasks, A, b, tol, meta and levels (None for a count model).

    Raises
    ------
    DataError
        When `data` is not an object, or a field is missing or of the wrong type.
    """
    if not isinstance(data, dict):
        raise DataError(f"{source}: expected a JSON object, got {type(data).__name__}")
    missing = [key for key in ("agent_types", "capabilities", "tasks", "A", "b") if key not in data]
    if missing:
        raise DataError(f"{source}: missing field {missing[0]!r}")
    names = {key: _name_list(data[key], source, key) for key in ("agent_types", "capabilities", "tasks")}
    features = data.get("features", "counts")
    if features not in FEATURES:
        raise DataError(f"{source}: field 'features' must be one of {FEATURES}, got {features!r}")
    if features == "levels" and "levels" not in data:
        raise DataError(f"{source}: missing field 'levels' (the model's features are 'levels')")
    meta = data.get("meta", {})
    if not isinstance(meta, dict):
        raise DataError(f"{source}: field 'meta' must be an object, got {type(meta).__name__}")
    levels = _numeric(data["levels"], source, "levels") if features == "levels" else None
    arrays = [_numeric(data[key], source, key) for key in ("A", "b")]
    tol = _numeric(data.get("tol", DEFAULT_TOL), source, "tol")
    if tol.ndim:
        raise DataError(f"{source}: field 'tol' must be a number")
    return (
        names["agent_types"],
        names["capabilities"],
        names["tasks"],
        arrays[0],
        arrays[1],
        float(tol),
        dict(meta),
        levels,
    )


def read_model_json(text_or_path: str | Path) -> tuple[object, str]:
    """The decoded JSON of a model given as text or a file path, and the source its errors name.

    Parameters
    ----------
    text_or_path : str or Path
        The JSON itself (a string starting with "{") or the file holding it.

    Returns
    -------
    data : object
        The decoded JSON.
    source : str
        The path, or "capability model JSON" for text.

    Raises
    ------
    DataError
        When the file cannot be read, is not text, is empty or is not valid JSON.
    """
    is_text = isinstance(text_or_path, str) and text_or_path.lstrip().startswith("{")
    source = "capability model JSON" if is_text else str(text_or_path)
    if is_text:
        text = str(text_or_path)
    else:
        try:
            text = Path(text_or_path).read_bytes().decode("utf-8")
        except OSError as exc:
            raise DataError(f"{source}: cannot read the model ({exc.strerror or exc})") from None
        except UnicodeDecodeError:
            raise DataError(f"{source}: not a text file (a model is JSON)") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        what = "empty" if not text.strip() else f"not valid JSON (line {exc.lineno}: {exc.msg})"
        raise DataError(f"{source}: {what}; rerun the learn stage to rewrite it") from None
    return data, source


def _name_list(value: object, source: str, key: str) -> tuple[str, ...]:
    """A field that must be a list of strings."""
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise DataError(f"{source}: field {key!r} must be a list of names")
    return tuple(value)


def _numeric(value: object, source: str, key: str) -> np.ndarray:
    """A field that must hold numbers (a number or a nested list of one shape)."""
    try:
        array = np.asarray(value)
        if array.dtype.kind not in "biuf":
            raise TypeError
        return array.astype(float)
    except (TypeError, ValueError):
        raise DataError(f"{source}: field {key!r} must hold numbers (a nested list, one shape)") from None
