"""SolveInfo: what one solve did and how long each phase took (`info` in allocation_report.json)."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, get_type_hints

import numpy as np

from capreq.status import SolverStatus

# A phase's objective is reported whenever the phase ran, as null when it found no plan.
_OBJECTIVE_OF_PHASE = {"heuristic_objective": "heuristic_seconds", "local_objective": "local_seconds"}


@dataclass
class SolveInfo:
    """Diagnostics of one `solve_allocation` call: phase timers, model sizes, solver states, bounds.

    A field stays None until the phase that sets it runs, and `to_dict` leaves unset fields out: a
    report lists what the solve did, e.g. the sweep's fields only when the strong formulation swept.
    The two phase objectives are the exception: they are written whenever their phase ran, as null
    when it found no plan. Times are wall-clock seconds.

    Attributes
    ----------
    preprocess_seconds : float
        Candidate teams, shortest paths and route bounds.
    threads : int
        Solver threads of the call.
    seconds_per_arc : float
        The build clock's rate: seconds a model build takes per arc (the slowest measured).
    heuristic_objective, heuristic_seconds : float
        Greedy insertion and annealing on the task order: its plan's objective (None: no plan
        within the deadline and energy limits) and its time.
    local_objective, local_seconds : float
        The plan-level large-neighbourhood search: the best plan's objective after it (None: still
        no plan) and its time.
    search_rounds : int
        Rounds of the plan search run after it because no exact model fitted the time left.
    floor_energy, floor_makespan, floor_bound : float
        The visit floor: least energy and makespan of any plan, and C_d * energy + C_t * makespan.
    assignment_bound, assignment_seconds : float
        The team-assignment bound (team choices under per-type energy and work budgets) and its time.
    flow_bound, flow_seconds : float
        The type-flow LP's bound (each type's visits as an arc flow, its work and batteries) and its time.
    feasibility : str
        "feasible" (a plan is returned), "infeasible" (proved: no plan exists) or "undecided" (the
        time ran out with neither a plan nor a proof that none exists).
    diagnosis : list of str
        With an infeasibility proof, what it asks for (a battery, a fleet, a deadline): necessary
        changes, not sufficient ones.
    exact : str
        Why no exact model was built (there was no time left to build it).
    energy_bound : str
        Why the energy-only solve of the arc model was skipped.
    energy_bound_seconds, energy_lower_bound : float
        The energy-only solve's time and the least energy of any plan it proved.
    labelling_seconds : float
        Listing the route relaxation's columns (strong formulation).
    decomposition : str
        Why the strong formulation's sweep was skipped (too many routes to list in time).
    route_columns, sweep_steps : int
        Columns of the route relaxation and deadlines the sweep solved.
    sweep_complete : bool
        The sweep's intervals cover every makespan from the floor to the horizon.
    sweep_seconds, sweep_bound : float
        The sweep's time (labelling included) and the least bound over its intervals.
    windows : int
        Exact windows solved.
    decomposition_seconds : float
        The whole strong formulation, windows included.
    subtour_cuts, cut_rounds : int
        Root cuts added to the arc model and LP rounds solved for them.
    root_lp_bound : float
        The last root LP's bound (NaN when no LP was solved to optimality).
    build_seconds : float
        Building the arc or paper model (cuts and MIP start included).
    variables, constraints : int
        Size of that model.
    milp_state : SolverStatus
        How the MILP ended (strong formulation: the decomposition as a whole).
    milp_seconds : float
        The MILP solver's time.
    decode_error : str
        Why a solved model's flow gave no schedule.
    agent_layer : bool
        True when the per-agent energy needed the agent-indexed layer (a second solve).
    team_policy : dict
        The team policy's report (`policy_report`), when the plan was made under one.

    Examples
    --------
    >>> info = SolveInfo(preprocess_seconds=0.01, threads=2, heuristic_objective=None, heuristic_seconds=0.2)
    >>> info.to_dict()
    {'preprocess_seconds': 0.01, 'threads': 2, 'heuristic_objective': None, 'heuristic_seconds': 0.2}
    >>> SolveInfo.from_dict(info.to_dict()) == info
    True
    >>> SolveInfo().to_dict()
    {}
    """

    preprocess_seconds: float | None = None
    threads: int | None = None
    seconds_per_arc: float | None = None
    heuristic_objective: float | None = None
    heuristic_seconds: float | None = None
    local_objective: float | None = None
    local_seconds: float | None = None
    search_rounds: int | None = None
    floor_energy: float | None = None
    floor_makespan: float | None = None
    floor_bound: float | None = None
    assignment_bound: float | None = None
    assignment_seconds: float | None = None
    flow_bound: float | None = None
    flow_seconds: float | None = None
    feasibility: str | None = None
    diagnosis: list[str] | None = None
    exact: str | None = None
    energy_bound: str | None = None
    energy_bound_seconds: float | None = None
    energy_lower_bound: float | None = None
    labelling_seconds: float | None = None
    decomposition: str | None = None
    route_columns: int | None = None
    sweep_steps: int | None = None
    sweep_complete: bool | None = None
    sweep_seconds: float | None = None
    sweep_bound: float | None = None
    windows: int | None = None
    decomposition_seconds: float | None = None
    subtour_cuts: int | None = None
    cut_rounds: int | None = None
    root_lp_bound: float | None = None
    build_seconds: float | None = None
    variables: int | None = None
    constraints: int | None = None
    milp_state: SolverStatus | None = None
    milp_seconds: float | None = None
    decode_error: str | None = None
    agent_layer: bool | None = None
    team_policy: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the fields that are set, in field order; NaN and infinite floats become None."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            phase = _OBJECTIVE_OF_PHASE.get(f.name)
            if value is None and (phase is None or getattr(self, phase) is None):
                continue
            out[f.name] = json_float(value) if isinstance(value, float) else value
        return out

    @classmethod
    def from_dict(cls, report: Mapping[str, Any]) -> SolveInfo:
        """The info that `to_dict` wrote; a null float is NaN again (a phase objective's: no plan).

        Keys this version does not know are left out.
        """
        names = {f.name for f in dataclasses.fields(cls)}
        data: dict[str, Any] = {}
        for key, value in report.items():
            if key not in names:
                continue
            if value is None and key in _float_fields() and key not in _OBJECTIVE_OF_PHASE:
                value = float("nan")
            elif key == "milp_state" and value is not None:
                value = SolverStatus(value)
            data[key] = value
        return cls(**data)


def json_float(value: float) -> float | None:
    """A JSON-safe float (None for NaN/inf)."""
    value = float(value)
    return value if np.isfinite(value) else None


@functools.cache
def _float_fields() -> frozenset[str]:
    """The fields holding a float."""
    return frozenset(name for name, hint in get_type_hints(SolveInfo).items() if hint == float | None)
