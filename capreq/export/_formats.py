"""The JSON and array exports: ITAGS-style traits, STRATA's Q and Y*, capreq's own JSON."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from capreq.errors import DataError
from capreq.export._problem import COUNTS, FEATURES, PlannerProblem
from capreq.io import read_json, write_bytes_atomic, write_with
from capreq.model import DEFAULT_TOL, CapabilityModel

ITAGS_FORMAT = "itags-traits"  # the `format` field of an ITAGS-style problem file
CAPREQ_FORMAT = "capreq-model"


def write_itags(problem: PlannerProblem, path: str | Path) -> Path:
    """An ITAGS-style trait problem: each species' traits (A's columns), each task's desired traits.

    The file holds ``traits`` (capability names), ``species`` (name, ``traits`` = A[:, k], and
    ``count`` when the fleet is known) and ``tasks`` (name, ``desired_traits`` = b[:, i]); a team
    meets a task when its summed traits reach every desired trait (minus ``tolerance``).
    """
    model = problem.model
    fleet = problem.fleet
    species: list[dict[str, Any]] = []
    for k, name in enumerate(model.agent_types):
        entry: dict[str, Any] = {"name": name, "traits": model.A[:, k].tolist()}
        if fleet is not None:
            entry["count"] = fleet[k]
        species.append(entry)
    doc = {
        "format": ITAGS_FORMAT,
        "traits": list(model.capabilities),
        "species": species,
        "tasks": [
            {"name": name, "desired_traits": model.b[:, i].tolist()} for i, name in enumerate(model.tasks)
        ],
        "tolerance": model.tol,
    }
    return write_bytes_atomic(path, json.dumps(doc, indent=2).encode())


def read_itags(path: str | Path) -> PlannerProblem:
    """Read a file `write_itags` wrote (or one of that shape) back into A, b and the fleet.

    Raises
    ------
    DataError
        Naming the file and the field at fault.
    """
    doc = _json_object(path)
    try:
        traits = [str(t) for t in doc["traits"]]
        species = list(doc["species"])
        tasks = list(doc["tasks"])
        cap = np.array([s["traits"] for s in species], dtype=float).reshape(len(species), len(traits))
        req = np.array([t["desired_traits"] for t in tasks], dtype=float).reshape(len(tasks), len(traits))
        counts = [s.get("count") for s in species]
        model = CapabilityModel(
            tuple(str(s["name"]) for s in species),
            tuple(traits),
            tuple(str(t["name"]) for t in tasks),
            cap.T,
            req.T,
            float(doc.get("tolerance", DEFAULT_TOL)),
        )
    except KeyError as exc:
        raise DataError(f"{path}: missing field {exc.args[0]!r}") from None
    except (TypeError, ValueError) as exc:
        raise DataError(f"{path}: traits must be one number per trait ({exc})") from None
    _refuse_non_finite(path, model)
    if all(c is None for c in counts):
        return PlannerProblem(model)
    if any(c is None for c in counts):
        raise DataError(f"{path}: some species have a `count` and some do not")
    return _with_fleet(path, model, counts)


def _refuse_non_finite(path: str | Path, model: CapabilityModel) -> None:
    """A null or infinite trait (JSON null reads as NaN) would make every team meet or miss silently."""
    for array, owners, field in ((model.A, model.agent_types, "species"), (model.b, model.tasks, "task")):
        bad = np.argwhere(~np.isfinite(array))
        if bad.size:
            c, j = bad[0]
            raise DataError(
                f"{path}: {field} {owners[j]!r} has no finite value for trait {model.capabilities[c]!r}"
            )


def write_strata(problem: PlannerProblem, path: str | Path) -> Path:
    """STRATA's arrays in a NumPy .npz: ``Q`` = A^T (species x traits), ``Y_star`` = b^T (tasks x traits).

    STRATA's requirement reads ``X^T Q >= Y*`` row by row here (a task's team must reach each
    desired trait; capreq's requirements are ``>=``, not STRATA's optional equality). ``species``,
    ``traits`` and ``tasks`` name the rows and columns; ``fleet`` (agents per species) is there when
    known, ``tol`` is the slack.
    """
    model = problem.model
    arrays: dict[str, Any] = {  # Any: numpy's stubs read **arrays as its keyword options
        "Q": model.A.T.copy(),
        "Y_star": model.b.T.copy(),
        "species": np.array(model.agent_types, dtype=str),
        "traits": np.array(model.capabilities, dtype=str),
        "tasks": np.array(model.tasks, dtype=str),
        "tol": np.array(model.tol),
    }
    if problem.fleet is not None:
        arrays["fleet"] = np.array(problem.fleet, dtype=np.int64)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)  # into memory first: savez appends .npz to a path without one
    return write_with(path, lambda handle: handle.write(buffer.getvalue()))


def read_strata(path: str | Path) -> PlannerProblem:
    """Read a `write_strata` .npz back (arrays only: nothing is unpickled).

    Raises
    ------
    DataError
        Naming the file and the array at fault.
    """
    path = Path(path)
    if not path.exists():
        raise DataError(f"{path}: file not found")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise DataError(f"{path}: not a NumPy .npz archive ({exc})") from None
    missing = [n for n in ("Q", "Y_star", "species", "traits", "tasks") if n not in arrays]
    if missing:
        raise DataError(f"{path}: missing array(s) {missing}")
    tol = float(arrays["tol"]) if "tol" in arrays else DEFAULT_TOL
    model = CapabilityModel(
        tuple(str(s) for s in arrays["species"]),
        tuple(str(t) for t in arrays["traits"]),
        tuple(str(t) for t in arrays["tasks"]),
        np.asarray(arrays["Q"], dtype=float).T,
        np.asarray(arrays["Y_star"], dtype=float).T,
        tol,
    )
    if "fleet" not in arrays:
        return PlannerProblem(model)
    return _with_fleet(path, model, arrays["fleet"].tolist())


def write_capreq(problem: PlannerProblem, path: str | Path) -> Path:
    """capreq's own JSON: the model.json fields (A, b, names, tol, meta), ``fleet`` when known and
    ``features`` for a "levels" model."""
    doc: dict[str, Any] = {"format": CAPREQ_FORMAT, **problem.model.to_dict()}
    if problem.fleet is not None:
        doc["fleet"] = problem.fleet_by_type()
    return write_bytes_atomic(path, json.dumps(doc, indent=2, default=float).encode())


def read_capreq(path: str | Path) -> PlannerProblem:
    """Read `write_capreq`'s JSON, or a plain model.json (then without a fleet), with its features.

    Raises
    ------
    DataError
        Naming the file and the field at fault.
    """
    doc = _json_object(path)
    model_features(doc, path)  # an unknown word is named before the fields it would need
    try:
        model = CapabilityModel.from_dict(doc)
    except DataError as exc:
        raise DataError(f"{path}: {exc}") from None
    fleet = doc.get("fleet")
    if fleet is None:
        return PlannerProblem(model)
    if not isinstance(fleet, dict) or set(fleet) != set(model.agent_types):
        raise DataError(f"{path}: `fleet` must map every agent type {list(model.agent_types)} to a count")
    problem = _with_fleet(path, model, [fleet[name] for name in model.agent_types])
    return PlannerProblem(model, problem.fleet)


def model_features(doc: dict[str, Any], path: str | Path) -> str:
    """A model JSON's ``features`` ("counts" when absent), naming the file when it is another word.

    Examples
    --------
    >>> model_features({"A": []}, "model.json"), model_features({"features": "levels"}, "model.json")
    ('counts', 'levels')
    >>> model_features({"features": "bins"}, "model.json")
    Traceback (most recent call last):
    ...
    capreq.errors.DataError: model.json: features 'bins': a capreq model's features are one of \
['counts', 'levels']
    """
    features = doc.get("features", COUNTS)
    if features not in FEATURES:
        raise DataError(
            f"{path}: features {features!r}: a capreq model's features are one of {list(FEATURES)}"
        )
    return str(features)


def _json_object(path: str | Path) -> dict[str, Any]:
    """A JSON file's top-level object, naming the file when it is not one."""
    try:
        doc = read_json(path)
    except (OSError, ValueError) as exc:  # ValueError: not JSON, or not UTF-8 text
        raise DataError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise DataError(f"{path}: expected a JSON object at the top level")
    return doc


def _with_fleet(path: str | Path, model: CapabilityModel, counts: list) -> PlannerProblem:
    """The problem with its fleet, naming the file when a count is not a whole number."""
    try:
        numbers = [float(c) for c in counts]
    except (TypeError, ValueError):
        raise DataError(f"{path}: fleet counts must be whole numbers, got {counts}") from None
    if any(not n.is_integer() for n in numbers):
        raise DataError(f"{path}: fleet counts must be whole numbers, got {counts}")
    try:
        return PlannerProblem(model, tuple(int(n) for n in numbers))
    except DataError as exc:
        raise DataError(f"{path}: {exc}") from None
