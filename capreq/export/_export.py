"""One entry point per direction: `export_problem` writes any format, `read_export` reads it back."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Literal

from capreq.errors import DataError
from capreq.export._formats import (
    read_capreq,
    read_itags,
    read_strata,
    write_capreq,
    write_itags,
    write_strata,
)
from capreq.export._lp import read_lp, write_lp
from capreq.export._problem import COUNTS, PlannerProblem, check_entries

ExportFormat = Literal["itags", "strata", "lp", "json"]
FORMATS: tuple[ExportFormat, ...] = ("itags", "strata", "lp", "json")
# the file name `capreq export` writes beside model.json when --out is not given
DEFAULT_NAMES: dict[str, str] = {
    "itags": "model.itags.json",
    "strata": "model.strata.npz",
    "lp": "model.lp",
    "json": "model.capreq.json",
}
LEVEL_FORMATS: tuple[ExportFormat, ...] = ("json",)  # the formats that carry a "levels" model
_WRITERS: dict[str, Callable[[PlannerProblem, str | Path], Path]] = {
    "itags": write_itags,
    "strata": write_strata,
    "lp": write_lp,
    "json": write_capreq,
}
_READERS: dict[str, Callable[[str | Path], PlannerProblem]] = {
    "itags": read_itags,
    "strata": read_strata,
    "lp": read_lp,
    "json": read_capreq,
}


def export_problem(problem: PlannerProblem, path: str | Path, fmt: str) -> Path:
    """Write `problem` as `fmt` (itags, strata, lp or json) to `path`, atomically.

    Parameters
    ----------
    problem : PlannerProblem
        The model and, optionally, the fleet.
    path : str or Path
        The file to write; for "lp" its suffix picks LP (``.lp``) or MPS (``.mps``).
    fmt : {"itags", "strata", "lp", "json"}
        The format (docs/export.md).

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    DataError
        For an unknown format; an A or b entry that is NaN, infinite or negative (naming the
        capability and the task or agent type, `check_entries`); a "levels" model in a format
        other than json; or what the format's writer cannot write (an LP name with a space).

    Examples
    --------
    >>> import tempfile
    >>> import numpy as np
    >>> from capreq.model import CapabilityModel
    >>> model = CapabilityModel(("scout", "lifter"), ("P", "ML"), ("look", "fetch"),
    ...                         [[1.0, 0.5], [0.0, 1.0]], [[1.0, 0.0], [0.0, 2.0]])
    >>> folder = tempfile.mkdtemp()
    >>> for fmt, name in [("itags", "p.json"), ("strata", "p.npz"), ("lp", "p.mps"), ("json", "c.json")]:
    ...     back = read_export(export_problem(PlannerProblem(model, (2, 2)), f"{folder}/{name}", fmt), fmt)
    ...     same = np.array_equal(back.model.A, model.A) and np.array_equal(back.model.b, model.b)
    ...     print(fmt, same, back.model.tasks, back.fleet)
    itags True ('look', 'fetch') (2, 2)
    strata True ('look', 'fetch') (2, 2)
    lp True ('look', 'fetch') (2, 2)
    json True ('look', 'fetch') (2, 2)
    """
    if fmt not in _WRITERS:
        raise DataError(f"unknown export format {fmt!r}; choose from {list(FORMATS)}")
    if problem.features != COUNTS and fmt not in LEVEL_FORMATS:
        raise DataError(
            f'a {problem.features!r} model (model.json "features": {problem.features!r}) cannot be '
            f"written as {fmt}: that format holds only the cumulative model A y >= b; use --format "
            f"{' or '.join(LEVEL_FORMATS)}"
        )
    check_entries(problem.model)
    return _WRITERS[fmt](problem, path)


def read_export(path: str | Path, fmt: str) -> PlannerProblem:
    """Read a file `export_problem` wrote as `fmt` back into a PlannerProblem.

    Raises
    ------
    DataError
        For an unknown format, or naming the file and field at fault.
    """
    if fmt not in _READERS:
        raise DataError(f"unknown export format {fmt!r}; choose from {list(FORMATS)}")
    return _READERS[fmt](path)
