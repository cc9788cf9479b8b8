"""The `allocation:` section: where the depot and tasks are, the fleet, weights and solver options."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

from pydantic import ConfigDict, Field, model_validator

from capreq.config._written import WrittenSection


class AllocationConfig(WrittenSection):
    """`allocation:` of an experiment config: where things are, the fleet, weights and solver options.

    Checked on its own here (places inside the area, counts and limits not negative, a team policy
    with a formulation that uses team lists); the names it uses are checked against the agent types
    and tasks by `ExperimentConfig` (`check_names`). It dumps as written (`WrittenSection`), so the
    allocate and execute stages' cache keys are those the section had as a free mapping.

    Examples
    --------
    >>> scen = AllocationConfig(task_locations={"look": [15, 10]})
    >>> scen.depot, scen.task_locations, scen.fleet, scen.solver, scen.formulation
    ((15.0, 0.0), {'look': (15.0, 10.0)}, 4, 'highs', 'strong')
    >>> scen.model_dump()
    {'task_locations': {'look': [15, 10]}}
    >>> AllocationConfig(task_locations={"look": [15, 40]})  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    pydantic_core._pydantic_core.ValidationError: 1 validation error for AllocationConfig
      Value error, task_locations: look at (15.0, 40.0) lies outside the 30 m area ...
    """

    model_config = ConfigDict(extra="forbid")

    area_m: float = Field(default=30.0, gt=0)  # the square outdoor area (paper: 30 x 30 m)
    depot: tuple[float, float] = (15.0, 0.0)  # start s and terminal u
    task_locations: dict[str, tuple[float, float]]  # task name -> (x, y) m, every task of the config
    fleet: dict[str, int] | int = 4  # agents per type (one number: the same for every type)
    energy_weight: float = Field(default=1.0, ge=0)  # C_d
    time_weight: float = Field(default=1.0, ge=0)  # C_t
    max_team_size: int | None = Field(default=None, ge=1)  # None: sampling.max_team_size
    energy_limit: dict[str, float] | float = 300.0  # one agent's budget (per type or one number)
    energy_model: Literal["agent", "type"] = "agent"
    horizon_s: float | None = Field(default=None, gt=0)  # mission deadline; None: derived
    solver: Literal["cbc", "highs"] = "highs"
    formulation: Literal["strong", "arc", "paper"] = "strong"
    time_limit_s: float = Field(default=60.0, gt=0)
    # which teams a plan may use (capreq.allocate.TeamPolicy, docs/uncertainty.md)
    teams: Literal["nominal", "evidence", "robust"] = "nominal"
    robust_level: float = Field(default=0.05, gt=0, lt=1)  # robust: pi(y) >= 1 - robust_level

    @model_validator(mode="after")
    def _inside(self) -> AllocationConfig:
        """Depot and tasks lie in the area; counts and limits are not negative.

        Each message starts with the field it names (`parse_config` puts ``allocation.`` before it).
        """
        if self.teams != "nominal" and self.formulation == "paper":
            raise ValueError(
                f"teams: {self.teams} needs formulation strong or arc (paper ignores team lists)"
            )
        where = [("depot", "", self.depot)]
        where += [("task_locations", f"{name} at ", xy) for name, xy in self.task_locations.items()]
        for field, what, (x, y) in where:
            if not (0 <= x <= self.area_m and 0 <= y <= self.area_m):
                raise ValueError(f"{field}: {what}({x}, {y}) lies outside the {self.area_m:g} m area")
        counts = self.fleet.values() if isinstance(self.fleet, dict) else [self.fleet]
        if any(int(c) < 0 for c in counts):
            raise ValueError("fleet: counts must be >= 0")
        limits = self.energy_limit.values() if isinstance(self.energy_limit, dict) else [self.energy_limit]
        if any(v < 0 for v in limits):
            raise ValueError("energy_limit: must be >= 0")
        return self

    def check_names(self, tasks: Sequence[str], agent_types: Sequence[str]) -> None:
        """Every task and agent type named is defined; every task has a place and, where the fleet or
        energy limit is given per type, every agent type a value.

        Parameters
        ----------
        tasks, agent_types : sequence of str
            The config's task and agent-type names.

        Raises
        ------
        ValueError
            Naming the field: ``allocation.task_locations: unknown task(s) ['lift']; known: [...]``,
            ``allocation.task_locations: no place for task(s) [...]``, ``allocation.fleet: no value
            for agent type(s) [...]``.

        Examples
        --------
        >>> scen = AllocationConfig(task_locations={"look": [1, 1], "lift": [2, 2]}, fleet={"scout": 2})
        >>> scen.check_names(["look", "fetch"], ["scout", "lifter"])
        Traceback (most recent call last):
        ...
        ValueError: allocation.task_locations: unknown task(s) ['lift']; known: ['fetch', 'look']
        """
        known_tasks, known_types = set(tasks), set(agent_types)
        for field, names, known in (
            ("task_locations", self.task_locations, known_tasks),
            ("fleet", self.fleet if isinstance(self.fleet, dict) else {}, known_types),
            ("energy_limit", self.energy_limit if isinstance(self.energy_limit, dict) else {}, known_types),
        ):
            unknown = sorted(set(names) - known)
            if unknown:
                kind = "task" if field == "task_locations" else "agent type"
                raise ValueError(f"allocation.{field}: unknown {kind}(s) {unknown}; known: {sorted(known)}")
        missing = [t for t in tasks if t not in self.task_locations]
        if missing:
            raise ValueError(f"allocation.task_locations: no place for task(s) {missing}")
        for field, value in (("fleet", self.fleet), ("energy_limit", self.energy_limit)):
            if isinstance(value, dict) and (missing := [t for t in agent_types if t not in value]):
                raise ValueError(f"allocation.{field}: no value for agent type(s) {missing}")
