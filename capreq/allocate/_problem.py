"""The allocation problem (learned A, b, fleet, travel/task times, energy) and its solver-neutral result."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import KW_ONLY, dataclass, field
from typing import Any, Literal

import numpy as np

from capreq.allocate._pulp import import_pulp
from capreq.allocate._solve_info import SolveInfo, json_float
from capreq.errors import DataError
from capreq.model import level_capability
from capreq.status import SolverStatus

EnergyModel = Literal["agent", "type"]
TOL = 1e-6


@dataclass
class AllocationProblem:
    """Teaming, routing and scheduling over tasks 0..M-1, start depot s = M and terminal u = M+1.

    Every agent used runs one route from s through some tasks to u. A task's team (the agents whose
    routes visit it) must meet ``capabilities @ team >= requirements[:, task] - tol``; its members
    start the task together and each stays its `task_time`. A plan costs
    ``energy_weight * total route energy + time_weight * makespan``. The arrays are converted to
    float (`fleet` to int) and checked on construction; the options after `energy_limit` are
    keyword-only.

    Parameters
    ----------
    capabilities : (C, K) array-like
        A: how much of each capability one agent of each of the K types holds.
    requirements : (C, M) array-like
        b: how much of each capability each of the M tasks requires.
    fleet : (K,) array-like of int
        Agents available per type.
    travel_time : (K, M+2, M+2) array-like
        Seconds an agent of type k takes from node i to node j (tasks, then s and u).
    task_time : (K, M) array-like
        Seconds an agent of type k stays at task i.
    travel_energy : (K, M+2, M+2) array-like
        Energy an agent of type k spends from node i to node j.
    energy_limit : (K,) array-like
        Energy budget of type k (per agent or per type, see `energy_model`).
    energy_weight : float, default 1.0
        C_d, the weight of the total route energy in the objective (finite, >= 0).
    time_weight : float, default 1.0
        C_t, the weight of the makespan t_u in the objective (finite, >= 0).
    max_team_size : int, optional
        Most agents in one task's team (>= 1); None: no cap.
    horizon_s : float, optional
        A mission deadline t_u <= horizon_s (> 0); None: a safe horizon is derived.
    energy_model : {"agent", "type"}, default "agent"
        "agent": every single agent's route energy within energy_limit[k] (exact); "type": all
        agents of type k together within energy_limit[k] (the paper's printed row).
    agent_types, task_names, capability_names : tuple of str, optional
        Display names (K, M and C of them); None: "type0", "task0", "capability0", ...
    tol : float, default 1e-7
        Slack on ``A @ y >= b``, as in CapabilityModel.
    levels : (C, K, L) array-like, optional
        A level model's weights (`capreq.model.CapabilityModel.levels`): the j-th agent of type k
        adds ``levels[c, k, j - 1]``, every agent beyond L the last weight; non-negative and
        non-increasing in j, with ``levels[:, :, 0]`` equal to `capabilities`. Every test of a
        team goes through `team_capability`, and the MILPs cover with `capability_terms`.

    Attributes
    ----------
    n_types : int
        K, the number of agent types.
    n_tasks : int
        M, the number of tasks.
    start, terminal : int
        The node indices of the depots s (M) and u (M+1).

    Raises
    ------
    DataError
        When an array has the wrong shape, a negative or non-finite entry, the fleet is not whole
        numbers, or a weight, the team cap, the horizon, the energy model or a list of names is
        invalid.

    Examples
    --------
    One agent type and one task 10 m from the depot that needs two agents (nodes: task, s, u):

    >>> import numpy as np
    >>> legs = np.array([[[0.0, 10.0, 10.0], [10.0, 0.0, 0.0], [10.0, 0.0, 0.0]]])
    >>> problem = AllocationProblem([[1.0]], [[2.0]], [3], legs, [[5.0]], legs, [100.0])
    >>> problem.n_types, problem.n_tasks, problem.start, problem.terminal
    (1, 1, 1, 2)
    >>> problem.team_valid(np.array([2]), task=0), problem.team_valid(np.array([1]), task=0)
    (True, False)
    >>> AllocationProblem([[1.0]], [[2.0]], [3], legs, [[5.0]], legs, [-1.0])
    Traceback (most recent call last):
    ...
    capreq.errors.DataError: energy_limit must be non-negative; energy_limit[0] = -1.0
    """

    capabilities: np.ndarray  # (C, K)
    requirements: np.ndarray  # (C, M)
    fleet: np.ndarray  # (K,)
    travel_time: np.ndarray  # (K, M+2, M+2)
    task_time: np.ndarray  # (K, M)
    travel_energy: np.ndarray  # (K, M+2, M+2)
    energy_limit: np.ndarray  # (K,)
    _: KW_ONLY  # the options below are keyword-only
    energy_weight: float = 1.0
    time_weight: float = 1.0
    max_team_size: int | None = None
    horizon_s: float | None = None
    energy_model: EnergyModel = "agent"
    agent_types: tuple[str, ...] | None = None
    task_names: tuple[str, ...] | None = None
    capability_names: tuple[str, ...] | None = None
    tol: float = 1e-7  # slack on A y >= b, as in CapabilityModel
    levels: np.ndarray | None = None  # (C, K, L) level weights of a level model; None: A @ y
    # (teams (n, K), task) -> (n,) bool: a team policy's extra test on the listed teams (TeamPolicy)
    team_filter: Callable[[np.ndarray, int], np.ndarray] | None = field(
        default=None, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        """Coerce arrays and name any disagreeing shape, negative time/energy or bad weight."""
        self.capabilities = _float_array("capabilities", self.capabilities, 2)
        self.requirements = _float_array("requirements", self.requirements, 2)
        n_caps, n_types = self.capabilities.shape
        if self.requirements.shape[0] != n_caps:
            raise DataError(
                f"requirements has {self.requirements.shape[0]} capability rows, capabilities has {n_caps}"
            )
        if np.any(self.requirements < 0):  # a negative need is met by nothing: it is a sign slip
            cap, task = (int(i) for i in np.argwhere(self.requirements < 0)[0])
            value = self.requirements[cap, task]
            raise DataError(f"requirements must be non-negative; requirements[{cap}, {task}] = {value}")
        n_tasks = self.requirements.shape[1]
        fleet = np.asarray(self.fleet)
        if fleet.shape != (n_types,):
            raise DataError(f"fleet must have shape ({n_types},), got {fleet.shape}")
        if np.any(fleet < 0) or np.any(np.round(fleet) != fleet):
            raise DataError(f"fleet must be non-negative integers, got {fleet.tolist()}")
        self.fleet = fleet.astype(np.int64)
        nodes = n_tasks + 2
        for name, shape in (
            ("travel_time", (n_types, nodes, nodes)),
            ("task_time", (n_types, n_tasks)),
            ("travel_energy", (n_types, nodes, nodes)),
            ("energy_limit", (n_types,)),
        ):
            value = _float_array(name, getattr(self, name), len(shape))
            if value.shape != shape:
                raise DataError(f"{name} must have shape {shape} (K, M+2 nodes), got {value.shape}")
            if np.any(value < 0):
                where = tuple(int(i) for i in np.argwhere(value < 0)[0])
                raise DataError(f"{name} must be non-negative; {name}{list(where)} = {value[where]}")
            setattr(self, name, value)
        for name in ("energy_weight", "time_weight"):
            if not np.isfinite(getattr(self, name)) or getattr(self, name) < 0:
                raise DataError(f"{name} must be finite and >= 0, got {getattr(self, name)}")
        if self.max_team_size is not None and int(self.max_team_size) < 1:
            raise DataError(f"max_team_size must be >= 1 or None, got {self.max_team_size}")
        if self.horizon_s is not None and not self.horizon_s > 0:
            raise DataError(f"horizon_s must be > 0 or None, got {self.horizon_s}")
        if self.energy_model not in ("agent", "type"):
            raise DataError(f"energy_model must be 'agent' or 'type', got {self.energy_model!r}")
        if self.levels is not None:
            self.levels = _checked_levels(self.levels, self.capabilities)
        for name, size in (("agent_types", n_types), ("task_names", n_tasks), ("capability_names", n_caps)):
            names = getattr(self, name)
            if names is not None and len(names) != size:
                raise DataError(f"{name} has {len(names)} names for {size} entries")

    @property
    def n_types(self) -> int:
        """K, the number of agent types."""
        return int(self.capabilities.shape[1])

    @property
    def n_tasks(self) -> int:
        """M, the number of tasks."""
        return int(self.requirements.shape[1])

    @property
    def start(self) -> int:
        """Node index of the start depot s."""
        return self.n_tasks

    @property
    def terminal(self) -> int:
        """Node index of the terminal depot u."""
        return self.n_tasks + 1

    def type_name(self, k: int) -> str:
        """Display name of agent type k."""
        return self.agent_types[k] if self.agent_types else f"type{k}"

    def task_name(self, i: int) -> str:
        """Display name of task i."""
        return self.task_names[i] if self.task_names else f"task{i}"

    def capability_name(self, c: int) -> str:
        """Display name of capability c."""
        return self.capability_names[c] if self.capability_names else f"capability{c}"

    def node_name(self, node: int) -> str:
        """Display name of a graph node (task, 's' or 'u')."""
        if node == self.start:
            return "s"
        if node == self.terminal:
            return "u"
        return self.task_name(node)

    def needs_team(self) -> np.ndarray:
        """(M,) bool: the empty team fails the task (some requirement is positive)."""
        return np.any(self.requirements > self.tol, axis=0)

    def team_valid(self, team: np.ndarray, task: int) -> bool:
        """A @ team >= b[:, task] - tol, and within the size cap."""
        team = np.asarray(team, dtype=float)
        if self.max_team_size is not None and team.sum() > self.max_team_size + TOL:
            return False
        return bool(np.all(self.team_capability(team) >= self.requirements[:, task] - self.tol))

    def team_capability(self, teams: np.ndarray) -> np.ndarray:
        """Capability of teams: (n, K) counts give (n, C), one (K,) team gives (C,).

        ``capabilities @ y`` for a cumulative model; a level model sums the weights its counts reach.
        """
        teams = np.asarray(teams, dtype=float)
        rows = np.atleast_2d(teams)
        totals = rows @ self.capabilities.T if self.levels is None else level_capability(self.levels, rows)
        return totals[0] if teams.ndim == 1 else totals

    def meets(self, teams: np.ndarray, task: int) -> np.ndarray:
        """(n,) bool: each team (n, K) meets task `task`'s requirements (no size cap)."""
        return np.all(self.team_capability(teams) >= self.requirements[:, task] - self.tol, axis=1)

    def level_weight(self, c: int, k: int, j: int) -> float:
        """What the j-th agent (1-based) of type k adds to capability c."""
        if self.levels is None:
            return float(self.capabilities[c, k])
        return float(self.levels[c, k, min(j, self.levels.shape[2]) - 1])

    def capability_terms(self, lp: Any, counts: Any, upper: np.ndarray, name: str) -> list[Any]:
        """Per capability the linear expression of a team's capability in a PuLP model.

        Parameters
        ----------
        lp : pulp.LpProblem
            The model to add variables and rows to.
        counts : sequence of PuLP variables or expressions
            The team's agents of each type (indexable by k).
        upper : (K,) int array
            Most agents of each type the team can hold.
        name : str
            A unique prefix for the new variables and rows.

        Returns
        -------
        list
            ``sum_k a_ck y_k`` for a cumulative model. A level model writes each y_k as a sum of
            descending binaries ``z_k1 >= z_k2 >= ...`` (``y_k = sum_j z_kj``, no big-M) and
            returns ``sum_kj w_ckj z_kj``: with non-increasing weights that is the weights y_k reaches.
        """
        pulp = import_pulp()
        n_caps = self.capabilities.shape[0]
        if self.levels is None:
            return [
                pulp.lpSum(self.capabilities[c, k] * counts[k] for k in range(self.n_types))
                for c in range(n_caps)
            ]
        binaries: dict[int, list[Any]] = {}
        for k in range(self.n_types):
            steps = [lp.add_variable(f"{name}_z_{k}_{j}", cat="Binary") for j in range(1, int(upper[k]) + 1)]
            lp += counts[k] == pulp.lpSum(steps), f"{name}_levels_{k}"
            for j in range(1, len(steps)):
                lp += steps[j - 1] >= steps[j], f"{name}_descend_{k}_{j}"
            binaries[k] = steps
        return [
            pulp.lpSum(
                self.level_weight(c, k, j) * z
                for k in range(self.n_types)
                for j, z in enumerate(binaries[k], start=1)
            )
            for c in range(n_caps)
        ]


@dataclass
class AllocationResult:
    """A solver-neutral plan: teams, one route per agent, start times, and how good it is.

    `solve_allocation` returns one whichever formulation and solver ran; `to_dict` and `from_dict`
    write and read it as allocation_report.json.

    Attributes
    ----------
    status : SolverStatus
        OPTIMAL (proved), FEASIBLE (a plan, not proved optimal), INFEASIBLE or NO_SOLUTION; a plain
        word is converted on construction.
    objective : float
        ``energy_weight * energy + time_weight * makespan`` of the plan (NaN without one).
    bound : float
        The best proved lower bound on the objective (NaN when unknown).
    gap : float
        ``(objective - bound) / |objective|`` (see `relative_gap`).
    solve_seconds : float
        Wall time of the solve.
    teams : (K, M) int array
        Agents of each type in each task's team.
    routes : list of (int, list of int)
        One (agent type, [s, task, ..., u]) per agent used.
    start_times : (M,) float array
        When each task starts (s); NaN for a task no agent serves (it needs none).
    makespan : float
        t_u, when the last agent reaches u.
    energy : float, default 0.0
        Total route energy.
    formulation, solver : str, default ""
        What produced the result ("strong", "arc" or "paper"; "highs" or "cbc").
    source : str, default ""
        "milp", "heuristic" (the fallback plan won) or "".
    message : str, default ""
        Why there is no plan, or where a heuristic plan came from.
    info : SolveInfo
        Diagnostics of the solve (phase times, heuristic objectives, model size, solver states).
    has_plan : bool
        Whether the result carries a plan (status optimal or feasible).

    Examples
    --------
    >>> import numpy as np
    >>> result = AllocationResult(
    ...     "optimal", 65.0, 65.0, 0.0, 0.03, np.array([[2]]), [(0, [1, 0, 2]), (0, [1, 0, 2])],
    ...     np.array([10.0]), 25.0, energy=40.0,
    ... )
    >>> result.status, result.has_plan
    (<SolverStatus.OPTIMAL: 'optimal'>, True)
    >>> report = result.to_dict()
    >>> report["routes"], report["start_times"]
    ([[0, [1, 0, 2]], [0, [1, 0, 2]]], [10.0])
    >>> AllocationResult.from_dict(report).makespan
    25.0
    """

    status: SolverStatus  # OPTIMAL, FEASIBLE, INFEASIBLE or NO_SOLUTION
    objective: float
    bound: float
    gap: float
    solve_seconds: float
    teams: np.ndarray  # (K, M) int
    routes: list[tuple[int, list[int]]]  # (agent_type, [s, ..., u]) per agent used
    start_times: np.ndarray  # (M,) s; NaN for a task no agent serves (needs none)
    makespan: float  # t_u
    energy: float = 0.0  # total route energy
    formulation: str = ""
    solver: str = ""
    source: str = ""  # "milp" | "heuristic" (the fallback plan) | ""
    message: str = ""
    info: SolveInfo = field(default_factory=SolveInfo)

    def __post_init__(self) -> None:
        """Hold the status as a SolverStatus (a report read back from JSON gives the plain word)."""
        self.status = SolverStatus(self.status)

    @property
    def has_plan(self) -> bool:
        """True when the result carries a plan (status optimal or feasible)."""
        return self.status.has_solution

    def to_dict(self) -> dict:
        """JSON-ready report (allocation_report.json)."""
        return {
            "status": self.status.value,
            "objective": json_float(self.objective),
            "bound": json_float(self.bound),
            "gap": json_float(self.gap),
            "solve_seconds": self.solve_seconds,
            "teams": np.asarray(self.teams).tolist(),
            "routes": [[int(k), [int(n) for n in r]] for k, r in self.routes],
            "start_times": [json_float(t) for t in np.asarray(self.start_times, dtype=float)],
            "makespan": json_float(self.makespan),
            "energy": json_float(self.energy),
            "formulation": self.formulation,
            "solver": self.solver,
            "source": self.source,
            "message": self.message,
            "info": self.info.to_dict(),
        }

    @classmethod
    def from_dict(cls, report: Mapping[str, Any]) -> AllocationResult:
        """The result that `to_dict` wrote (allocation_report.json); JSON nulls become NaN again."""
        names = {f.name for f in dataclasses.fields(cls)}
        data = {k: v for k, v in report.items() if k in names}
        for key in ("objective", "bound", "gap", "makespan", "energy"):
            if key in data:
                data[key] = float("nan") if data[key] is None else float(data[key])
        data["teams"] = np.asarray(data.get("teams", []), dtype=int)
        data["routes"] = [(int(k), [int(n) for n in path]) for k, path in data.get("routes", [])]
        data["start_times"] = np.array(
            [np.nan if t is None else t for t in data.get("start_times", [])], dtype=float
        )
        if "info" in data:
            data["info"] = SolveInfo.from_dict(data["info"])
        return cls(**data)


def relative_gap(objective: float, bound: float) -> float:
    """(objective - bound) / |objective|, 0 when both vanish, NaN when either is unknown.

    Parameters
    ----------
    objective : float
        The objective of a plan.
    bound : float
        A proved lower bound on the optimum.

    Returns
    -------
    float
        The relative optimality gap, at least 0; NaN when either number is not finite, or the
        objective is 0 and the bound is not.

    Examples
    --------
    >>> relative_gap(100.0, 95.0)
    0.05
    >>> relative_gap(0.0, 0.0), relative_gap(100.0, float("nan"))
    (0.0, nan)
    """
    if not (np.isfinite(objective) and np.isfinite(bound)):
        return float("nan")
    if abs(objective) < 1e-9:
        return 0.0 if abs(bound) < 1e-9 else float("nan")
    return max(0.0, (objective - bound) / abs(objective))


def _checked_levels(levels: object, capabilities: np.ndarray) -> np.ndarray:
    """Level weights (C, K, L): non-negative, non-increasing in the level, first level = A."""
    array = _float_array("levels", levels, 3)
    if array.shape[:2] != capabilities.shape or array.shape[2] < 1:
        raise DataError(f"levels must have shape {(*capabilities.shape, 'L')}, got {array.shape}")
    if np.any(array < 0) or np.any(np.diff(array, axis=2) > 1e-12):
        raise DataError("levels must be non-negative and non-increasing along the level axis")
    if not np.allclose(array[:, :, 0], capabilities):
        raise DataError("levels[:, :, 0] must equal capabilities (what one agent adds)")
    return array


def _float_array(name: str, value: object, ndim: int) -> np.ndarray:
    """A float array with ndim dimensions and finite entries, or a DataError naming it."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DataError(f"{name}: not numeric ({exc})") from None
    if array.ndim != ndim:
        raise DataError(f"{name} must be {ndim}-dimensional, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise DataError(f"{name} has non-finite entries")
    return array
