"""The capability model class: named A (C x K) and b (C x M), predict(), its tables and its JSON."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from capreq.errors import DataError
from capreq.io import write_bytes_atomic
from capreq.model._features import DEFAULT_TOL, level_capability
from capreq.model._json import model_fields, read_model_json


@dataclass(frozen=True)
class CapabilityModel:
    """Named capability matrix A (C x K) and requirement matrix b (C x M): the learned model.

    A team y (agents per type, in `agent_types` order) is predicted valid for task i when
    ``A @ y >= b[:, i] - tol`` on every capability row (the paper's eq. 13). The matrices are
    converted to float arrays and checked against the names on construction.

    Parameters
    ----------
    agent_types : tuple of str
        Agent-type names: the K columns of A and the order of every team vector.
    capabilities : tuple of str
        Capability names: the C rows of A and b.
    tasks : tuple of str
        Task names: the M columns of b.
    capability_matrix : (C, K) array-like
        A: how much of each capability one agent of each type holds.
    requirement_matrix : (C, M) array-like
        b: how much of each capability each task requires.
    tol : float, default 1e-7
        Slack of the prediction ``A @ y >= b - tol``.
    meta : dict, optional
        Free-form fit information (the learner stores its settings and LP statuses); written to
        JSON, ignored by ``==``.
    levels : (C, K, L) array-like, optional
        Level weights: the j-th agent of type k adds ``levels[c, k, j - 1]`` to capability c, and
        every agent beyond L the last weight. Given, `features` is "levels" and A is the first
        level, ``levels[:, :, 0]`` (what one agent adds); None: the cumulative model ``A @ y``.

    Attributes
    ----------
    A : (C, K) float array
        The capability matrix (`capability_matrix`).
    b : (C, M) float array
        The requirement matrix (`requirement_matrix`), one column per task.

    features : str
        "counts" (``A @ y``) or "levels" (the level weights).

    Raises
    ------
    DataError
        When a matrix's shape disagrees with the names, a name appears twice, or the level
        weights are not (C, K, L) with A as their first level.

    Examples
    --------
    >>> import numpy as np
    >>> model = CapabilityModel(
    ...     ("scout", "lifter"),
    ...     ("P", "M"),
    ...     ("look", "fetch"),
    ...     np.array([[0.5, 0.5], [0.0, 1.0]]),
    ...     np.array([[1.0, 0.0], [0.0, 1.0]]),
    ... )
    >>> model.predict(np.array([[2, 0], [2, 0], [0, 1]]), ["look", "fetch", "fetch"]).tolist()
    [True, False, True]
    >>> model.team_capability(np.array([[2, 0]])).tolist()
    [[1.0, 0.0]]
    >>> back = CapabilityModel.from_json(model.to_json())
    >>> back.tasks, np.array_equal(back.A, model.A)
    (('look', 'fetch'), True)
    """

    agent_types: tuple[str, ...]
    capabilities: tuple[str, ...]
    tasks: tuple[str, ...]
    capability_matrix: np.ndarray  # (C, K)
    requirement_matrix: np.ndarray  # (C, M)
    tol: float = DEFAULT_TOL
    meta: dict = field(default_factory=dict, compare=False)
    levels: np.ndarray | None = None  # (C, K, L) level weights; None: cumulative A @ y

    def __post_init__(self) -> None:
        """Coerce to tuples/float arrays and check shapes against the names."""
        object.__setattr__(self, "agent_types", tuple(self.agent_types))
        object.__setattr__(self, "capabilities", tuple(self.capabilities))
        object.__setattr__(self, "tasks", tuple(self.tasks))
        cap = np.asarray(self.capability_matrix, dtype=float)
        req = np.asarray(self.requirement_matrix, dtype=float)
        shape_a = (len(self.capabilities), len(self.agent_types))
        shape_b = (len(self.capabilities), len(self.tasks))
        if cap.shape != shape_a:
            raise DataError(f"capability_matrix has shape {cap.shape}, names give {shape_a}")
        if req.shape != shape_b:
            raise DataError(f"requirement_matrix has shape {req.shape}, names give {shape_b}")
        for label, names in (
            ("agent type", self.agent_types),
            ("capability", self.capabilities),
            ("task", self.tasks),
        ):
            dupes = sorted({n for n in names if names.count(n) > 1})
            if dupes:
                raise DataError(f"duplicate {label} name(s): {dupes}")
        object.__setattr__(self, "capability_matrix", cap)
        object.__setattr__(self, "requirement_matrix", req)
        if self.levels is not None:
            levels = np.asarray(self.levels, dtype=float)
            if levels.ndim != 3 or levels.shape[:2] != shape_a or levels.shape[2] < 1:
                raise DataError(f"levels has shape {levels.shape}, names give (C, K, L) = {(*shape_a, 'L')}")
            if not np.allclose(levels[:, :, 0], cap):
                raise DataError("levels[:, :, 0] must equal capability_matrix (what one agent adds)")
            object.__setattr__(self, "levels", levels)

    def __eq__(self, other: object) -> bool:
        """Same names, tol, A, b and level weights (meta is ignored)."""
        if not isinstance(other, CapabilityModel):
            return NotImplemented
        if self.levels is None or other.levels is None:
            same_levels = self.levels is None and other.levels is None
        else:
            same_levels = np.array_equal(self.levels, other.levels)
        return bool(
            (self.agent_types, self.capabilities, self.tasks, self.tol)
            == (other.agent_types, other.capabilities, other.tasks, other.tol)
            and np.array_equal(self.capability_matrix, other.capability_matrix)
            and np.array_equal(self.requirement_matrix, other.requirement_matrix)
            and same_levels
        )

    @property
    def features(self) -> str:
        """ "counts" (A @ y) or "levels" (per-agent level weights)."""
        return "counts" if self.levels is None else "levels"

    @property
    def A(self) -> np.ndarray:
        """The capability matrix A (C x K)."""
        return self.capability_matrix

    @property
    def b(self) -> np.ndarray:
        """The requirement matrix b (C x M), one column per task."""
        return self.requirement_matrix

    def task_index(self, tasks: Sequence[str | int] | np.ndarray) -> np.ndarray:
        """Map task names (or indices) to integer indices, naming any unknown task."""
        lookup = {name: i for i, name in enumerate(self.tasks)}
        out = np.empty(len(tasks), dtype=np.int64)
        for row, task in enumerate(tasks):
            if isinstance(task, (int, np.integer)):
                if not 0 <= int(task) < len(self.tasks):
                    raise DataError(f"row {row}: task index {task} out of range")
                out[row] = int(task)
            elif task in lookup:
                out[row] = lookup[task]
            else:
                raise DataError(f"row {row}: unknown task {task!r}; known: {list(self.tasks)}")
        return out

    def predict(self, teams: np.ndarray, tasks: Sequence[str | int] | np.ndarray) -> np.ndarray:
        """(n,) bool: is each team (n, K counts) valid for its task, A @ y >= b - tol on every row."""
        teams = np.asarray(teams, dtype=float)
        if teams.ndim != 2 or teams.shape[1] != len(self.agent_types):
            raise DataError(f"teams must be (n, {len(self.agent_types)}), got {teams.shape}")
        task_idx = self.task_index(tasks)
        if len(task_idx) != len(teams):
            raise DataError(f"{len(teams)} teams but {len(task_idx)} tasks")
        totals = self.team_capability(teams)
        needed = self.requirement_matrix[:, task_idx].T
        return np.all(totals >= needed - self.tol, axis=1)

    def team_capability(self, teams: np.ndarray) -> np.ndarray:
        """(n, C) total capability of each team: A @ y, or the level weights its counts reach."""
        teams = np.asarray(teams, dtype=float)
        if self.levels is not None:
            return level_capability(self.levels, teams)
        return teams @ self.capability_matrix.T

    def capability_table(self) -> pd.DataFrame:
        """Long form (capability, agent_type, value)."""
        cap_names, agent_names = np.meshgrid(self.capabilities, self.agent_types, indexing="ij")
        return pd.DataFrame(
            {
                "capability": cap_names.ravel(),
                "agent_type": agent_names.ravel(),
                "value": self.capability_matrix.ravel(),
            }
        )

    def requirement_table(self) -> pd.DataFrame:
        """Long form (task, capability, value)."""
        task_names, cap_names = np.meshgrid(self.tasks, self.capabilities, indexing="ij")
        return pd.DataFrame(
            {
                "task": task_names.ravel(),
                "capability": cap_names.ravel(),
                "value": self.requirement_matrix.T.ravel(),
            }
        )

    @classmethod
    def from_tables(
        cls,
        capability_table: pd.DataFrame,
        requirement_table: pd.DataFrame,
        *,
        agent_types: Sequence[str] | None = None,
        capabilities: Sequence[str] | None = None,
        tasks: Sequence[str] | None = None,
    ) -> CapabilityModel:
        """Rebuild from the long-form tables; name order is taken from first appearance.

        Parameters
        ----------
        capability_table : DataFrame
            Columns capability, agent_type, value (as `capability_table` writes them).
        requirement_table : DataFrame
            Columns task, capability, value (as `requirement_table` writes them).
        agent_types, capabilities, tasks : sequence of str, optional
            The name orders to use; by default the order of first appearance in the tables.
            Pairs missing from a table are 0.

        Returns
        -------
        CapabilityModel
            The model (default tol, empty meta).

        Raises
        ------
        DataError
            When a table lacks one of its columns.
        """
        for name, df, cols in (
            ("capability table", capability_table, ["capability", "agent_type", "value"]),
            ("requirement table", requirement_table, ["task", "capability", "value"]),
        ):
            missing = [c for c in cols if c not in df.columns]
            if missing:
                raise DataError(f"{name}: missing column(s) {missing}")
        agent_types = list(agent_types or pd.unique(capability_table["agent_type"]))
        capabilities = list(capabilities or pd.unique(capability_table["capability"]))
        tasks = list(tasks or pd.unique(requirement_table["task"]))
        cap = (
            capability_table.pivot_table(
                index="capability", columns="agent_type", values="value", aggfunc="first"
            )
            .reindex(index=capabilities, columns=agent_types)
            .fillna(0.0)
        )
        req = (
            requirement_table.pivot_table(index="capability", columns="task", values="value", aggfunc="first")
            .reindex(index=capabilities, columns=tasks)
            .fillna(0.0)
        )
        return cls(tuple(agent_types), tuple(capabilities), tuple(tasks), cap.to_numpy(), req.to_numpy())

    def to_dict(self) -> dict:
        """JSON-ready dict; a level model also writes ``"features": "levels"`` and its weights."""
        out = {
            "agent_types": list(self.agent_types),
            "capabilities": list(self.capabilities),
            "tasks": list(self.tasks),
            "A": self.capability_matrix.tolist(),
            "b": self.requirement_matrix.tolist(),
            "tol": self.tol,
            "meta": self.meta,
        }
        if self.levels is not None:
            out["features"] = "levels"
            out["levels"] = self.levels.tolist()
        return out

    @classmethod
    def from_dict(cls, data: object, source: str = "capability model JSON") -> CapabilityModel:
        """Inverse of to_dict; a missing or wrongly typed field is a DataError naming `source` and it."""
        args = model_fields(data, source)
        try:
            return cls(*args)
        except (DataError, TypeError) as exc:
            raise DataError(f"{source}: {exc}") from None

    def to_json(self, path: str | Path | None = None) -> str:
        """Serialise to JSON (and write it atomically when a path is given)."""
        text = json.dumps(self.to_dict(), indent=2, default=float)
        if path is not None:
            write_bytes_atomic(path, text.encode())
        return text

    @classmethod
    def from_json(cls, text_or_path: str | Path) -> CapabilityModel:
        """Load from a JSON string or file path; unreadable or malformed JSON is a DataError naming it."""
        data, source = read_model_json(text_or_path)
        return cls.from_dict(data, source)
