"""What every export carries: the learned model and, when known, the fleet."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from capreq.config import ExperimentConfig
from capreq.errors import DataError
from capreq.io import read_json
from capreq.model import FEATURES, CapabilityModel

COUNTS = FEATURES[0]  # model.json without "features", or "counts": the cumulative model A @ y >= b


@dataclass(frozen=True)
class PlannerProblem:
    """A learned model A, b with the fleet it may plan with: what the exports write and read back.

    Parameters
    ----------
    model : CapabilityModel
        A (C, K) and b (C, M) with their names; a team y is valid for task i when
        ``A @ y >= b[:, i] - model.tol``.
    fleet : tuple of int, optional
        Agents per type, in `model.agent_types` order; None when the export has no fleet.
    features : {"counts", "levels"}, default "counts"
        What a team's agents add up: "counts" is the cumulative model ``A @ y >= b``, which every
        format writes; "levels" (model.json ``"features": "levels"``) only the json format carries.

    Raises
    ------
    DataError
        When the fleet has another length than the agent types or a negative count, or the
        features are neither.

    Examples
    --------
    >>> from capreq.model import CapabilityModel
    >>> model = CapabilityModel(("scout",), ("P",), ("look",), [[0.5]], [[1.0]])
    >>> problem = PlannerProblem(model, fleet=(3,))
    >>> problem.fleet_by_type()
    {'scout': 3}
    >>> problem.valid([[2], [1]], 0).tolist()
    [True, False]
    """

    model: CapabilityModel
    fleet: tuple[int, ...] | None = None

    @property
    def features(self) -> str:
        """The model's features: "counts" (``A @ y``) or "levels" (its level weights)."""
        return self.model.features

    def __post_init__(self) -> None:
        """Check the fleet against the agent types."""
        if self.fleet is None:
            return
        fleet = tuple(int(n) for n in self.fleet)
        if len(fleet) != len(self.model.agent_types):
            raise DataError(
                f"fleet has {len(fleet)} counts, the model {len(self.model.agent_types)} agent types"
            )
        if any(n < 0 for n in fleet):
            raise DataError(f"fleet counts must be >= 0, got {fleet}")
        object.__setattr__(self, "fleet", fleet)

    def fleet_by_type(self) -> dict[str, int] | None:
        """The fleet as {agent type: count}, or None."""
        return None if self.fleet is None else dict(zip(self.model.agent_types, self.fleet, strict=True))

    def valid(self, teams: np.ndarray | list, task: int) -> np.ndarray:
        """(n,) bool: is each team (n, K agents per type) valid for task index `task`."""
        teams = np.asarray(teams)
        return self.model.predict(teams, np.full(len(teams), task))


def check_entries(model: CapabilityModel) -> None:
    """Refuse A or b entries no planner can use: NaN, infinite or negative, naming where they are.

    A planner reading b = inf drops the row (the task then needs nothing): it is what the learner's
    ``on_degenerate="report"`` writes for a task that no team did, so the model has no requirement
    to give there.

    Raises
    ------
    DataError
        Naming the capability and the task (b) or the agent type (A) of the first bad entry.

    Examples
    --------
    >>> from capreq.model import CapabilityModel
    >>> check_entries(CapabilityModel(("scout",), ("P",), ("look",), [[0.5]], [[float("inf")]]))
    Traceback (most recent call last):
    ...
    capreq.errors.DataError: b[P, look] = inf: not a finite requirement (no valid team of task 'look' \
was seen, so the learner found no bound); a planner would drop the row: learn from a valid trial of \
'look' or leave the task out
    """
    for label, matrix, columns, kind in (
        ("A", model.A, model.agent_types, "agent type"),
        ("b", model.b, model.tasks, "task"),
    ):
        bad = np.argwhere(~np.isfinite(matrix) | (matrix < 0))
        if not len(bad):
            continue
        c, j = (int(n) for n in bad[0])
        value, where = float(matrix[c, j]), f"{label}[{model.capabilities[c]}, {columns[j]}]"
        if value < 0:
            raise DataError(
                f"{where} = {value:g}: negative (capability {model.capabilities[c]!r} of {kind} "
                f"{columns[j]!r}); a capreq model's entries are >= 0"
            )
        why = (
            f"no valid team of task {columns[j]!r} was seen, so the learner found no bound); a planner "
            f"would drop the row: learn from a valid trial of {columns[j]!r} or leave the task out"
            if label == "b" and value == np.inf
            else f"capability {model.capabilities[c]!r} of {kind} {columns[j]!r})"
        )
        raise DataError(
            f"{where} = {value:g}: not a finite {'requirement' if label == 'b' else 'capability'} ({why}"
        )


def fleet_from_config(config: ExperimentConfig, model: CapabilityModel) -> tuple[int, ...]:
    """Agents per type of the config's `allocation:` section, in the model's agent-type order.

    Raises
    ------
    DataError
        When the config has no `allocation:` section, or its agent types differ from the model's.
    """
    if config.allocation is None:
        raise DataError(f"config {config.experiment!r}: no `allocation:` section, so no fleet")
    if tuple(config.agent_type_names) != model.agent_types:
        raise DataError(
            f"config agent types {config.agent_type_names} differ from the model's {list(model.agent_types)}"
        )
    fleet = config.allocation.fleet  # validated with the config: a mapping names every agent type
    if isinstance(fleet, Mapping):
        return tuple(int(fleet.get(name, 0)) for name in model.agent_types)
    return (int(fleet),) * len(model.agent_types)


def fleet_from_plan(report_path: str | Path, model: CapabilityModel) -> tuple[int, ...]:
    """Agents per type that a plan's routes use (an `allocation_report.json`).

    Raises
    ------
    DataError
        When the file is missing, is not an allocation report, or names an agent type the model
        does not have.
    """
    data = read_json(report_path)
    routes = data.get("routes") if isinstance(data, dict) else None
    if not isinstance(routes, list):
        raise DataError(f"{report_path}: not an allocation report (no `routes` list)")
    counts = [0] * len(model.agent_types)
    for n, route in enumerate(routes):
        try:
            k = int(route[0])
        except (TypeError, ValueError, IndexError):
            raise DataError(f"{report_path}: routes[{n}] is not [agent_type, path]") from None
        if not 0 <= k < len(counts):
            raise DataError(f"{report_path}: routes[{n}] uses agent type {k}; the model has {len(counts)}")
        counts[k] += 1
    return tuple(counts)
