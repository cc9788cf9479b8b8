"""The A y >= b block as an LP or MPS file, written and read by HiGHS (highspy)."""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from capreq.errors import DataError
from capreq.export._problem import PlannerProblem
from capreq.io import atomic_path
from capreq.model import CapabilityModel

LP_SUFFIXES = (".lp", ".mps")
# LP and MPS names may not hold spaces or operators; "." separates the parts of capreq's names
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def write_lp(problem: PlannerProblem, path: str | Path) -> Path:
    """Every task's team as integer variables ``y.<type>.<task>`` with rows ``<capability>.<task>``.

    Row ``c.i`` is ``sum_k A[c, k] y.k.i >= b[c, i]``: a team is feasible for task i exactly when
    capreq predicts it valid (up to the model's tol). The objective is the total team size, so a
    MILP solver returns a smallest valid team per task; each ``y`` is bounded by the fleet when
    known. The suffix picks the format: ``.lp`` (CPLEX LP) or ``.mps`` (free MPS).

    Raises
    ------
    DataError
        When the suffix is neither, or a name cannot be written in those formats.
    """
    import highspy  # heavy: only the LP export needs it

    path = Path(path)
    if path.suffix.lower() not in LP_SUFFIXES:
        raise DataError(f"{path}: an LP export is written as .lp or .mps, not {path.suffix or 'no suffix'!r}")
    model = problem.model
    _check_names(model)
    n_types, n_tasks = len(model.agent_types), len(model.tasks)
    n_cols = n_types * n_tasks
    upper = np.full(n_cols, highspy.kHighsInf)
    if problem.fleet is not None:
        upper = np.tile(np.array(problem.fleet, dtype=float), n_tasks)
    highs = _quiet(highspy.Highs())
    highs.addVars(n_cols, np.zeros(n_cols), upper)
    highs.changeColsIntegrality(
        n_cols, np.arange(n_cols, dtype=np.int32), np.array([highspy.HighsVarType.kInteger] * n_cols)
    )
    highs.changeColsCost(n_cols, np.arange(n_cols, dtype=np.int32), np.ones(n_cols))
    for i, task in enumerate(model.tasks):
        for k, agent in enumerate(model.agent_types):
            highs.passColName(i * n_types + k, f"y.{agent}.{task}")
        for c, capability in enumerate(model.capabilities):
            cols = np.flatnonzero(model.A[c] != 0)
            highs.addRow(
                float(model.b[c, i]),
                highspy.kHighsInf,
                len(cols),
                (i * n_types + cols).astype(np.int32),
                model.A[c, cols].astype(float),
            )
            highs.passRowName(i * len(model.capabilities) + c, f"{capability}.{task}")
    rows = [f"{capability}.{task}" for task in model.tasks for capability in model.capabilities]
    if list(highs.getLp().row_names_) != rows:  # HiGHS names every row r0, r1, ... when one is missing
        raise DataError(f"{path}: HiGHS lost the row names <capability>.<task>; nothing was written")
    with atomic_path(path, suffix=path.suffix.lower()) as tmp:
        staging = tmp.with_suffix("")  # HiGHS picks the format by the suffix: .lp or .mps, not .tmp
        try:
            if highs.writeModel(str(staging)) == highspy.HighsStatus.kError:
                raise DataError(f"{path}: HiGHS could not write the model")
            os.replace(staging, tmp)
        finally:
            staging.unlink(missing_ok=True)
    return path


def read_lp(path: str | Path) -> PlannerProblem:
    """Read an LP or MPS file `write_lp` wrote back into A, b (names from its columns and rows).

    A is read from every task's rows and must agree between tasks; the fleet comes back when every
    ``y`` has a finite upper bound, the same for a type in every task.

    Raises
    ------
    DataError
        When the file is missing, HiGHS cannot read it, or its names or coefficients are not those
        of a `write_lp` block (naming the column or row).
    """
    import highspy  # heavy: only the LP export needs it

    path = Path(path)
    if not path.exists():
        raise DataError(f"{path}: file not found")
    highs = _quiet(highspy.Highs())
    if highs.readModel(str(path)) == highspy.HighsStatus.kError:
        raise DataError(f"{path}: HiGHS cannot read it as an LP or MPS model")
    lp = highs.getLp()
    cols = [_split(path, name, "column", 3) for name in lp.col_names_]
    rows = [_split(path, name, "row", 2) for name in lp.row_names_]
    if any(part[0] != "y" for part in cols):
        raise DataError(f"{path}: columns must be named y.<agent type>.<task>")
    agent_types = _unique(part[1] for part in cols)
    tasks = _unique(part[2] for part in cols)
    capabilities = _unique(part[0] for part in rows)
    col_at = {(part[1], part[2]): j for j, part in enumerate(cols)}
    cap = np.full((len(capabilities), len(agent_types)), np.nan)
    req = np.zeros((len(capabilities), len(tasks)))
    dense = _dense(lp, len(rows), len(cols))
    for r, (capability, task) in enumerate(rows):
        if task not in tasks:
            raise DataError(f"{path}: row {capability}.{task} names a task with no columns")
        c, i = capabilities.index(capability), tasks.index(task)
        req[c, i] = lp.row_lower_[r]
        for k, agent in enumerate(agent_types):
            j = col_at.get((agent, task))
            if j is None:
                raise DataError(f"{path}: no column y.{agent}.{task}")
            value = dense[r, j]
            if np.isnan(cap[c, k]):
                cap[c, k] = value
            elif cap[c, k] != value:
                raise DataError(
                    f"{path}: row {capability}.{task} gives {agent} {value:g} of {capability}, "
                    f"another task's row {cap[c, k]:g}"
                )
    model = CapabilityModel(agent_types, capabilities, tasks, np.nan_to_num(cap), req)
    return PlannerProblem(model, _fleet(lp, agent_types, tasks, col_at))


def _quiet(highs: Any) -> Any:
    """A Highs instance that prints nothing."""
    highs.setOptionValue("output_flag", False)
    return highs


def _check_names(model: CapabilityModel) -> None:
    """Every name must be an identifier: LP/MPS names cannot carry spaces or operators."""
    for kind, names in (
        ("agent type", model.agent_types),
        ("capability", model.capabilities),
        ("task", model.tasks),
    ):
        for name in names:
            if not _NAME.fullmatch(name):
                raise DataError(
                    f"{kind} {name!r}: an LP/MPS export needs names of letters, digits and '_' "
                    "(use the itags, strata or json format)"
                )


def _split(path: Path, name: str, kind: str, parts: int) -> tuple[str, ...]:
    """A column or row name cut at its dots, naming it when it has the wrong number of parts."""
    found = tuple(name.split("."))
    if len(found) != parts:
        raise DataError(f"{path}: {kind} {name!r} is not a capreq export name")
    return found


def _unique(names: Any) -> tuple[str, ...]:
    """Names in order of first appearance."""
    return tuple(dict.fromkeys(names))


def _dense(lp: Any, n_rows: int, n_cols: int) -> np.ndarray:
    """The constraint matrix as a dense (rows, cols) array, whichever way HiGHS stores it."""
    import highspy

    matrix = lp.a_matrix_
    out = np.zeros((n_rows, n_cols))
    start, index, value = list(matrix.start_), list(matrix.index_), list(matrix.value_)
    colwise = matrix.format_ == highspy.MatrixFormat.kColwise
    for outer in range(len(start) - 1):
        for pos in range(start[outer], start[outer + 1]):
            if colwise:
                out[index[pos], outer] = value[pos]
            else:
                out[outer, index[pos]] = value[pos]
    return out


def _fleet(
    lp: Any, agent_types: tuple[str, ...], tasks: tuple[str, ...], col_at: dict[tuple[str, str], int]
) -> tuple[int, ...] | None:
    """Agents per type from the columns' upper bounds, or None when they are unbounded or disagree."""
    fleet = []
    for agent in agent_types:
        bounds = {float(lp.col_upper_[col_at[(agent, task)]]) for task in tasks}
        if len(bounds) != 1 or not np.isfinite(next(iter(bounds))):
            return None
        fleet.append(int(next(iter(bounds))))
    return tuple(fleet)
