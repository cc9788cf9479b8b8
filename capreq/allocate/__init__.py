"""Allocation: teams, routes and a schedule that meet the learned requirements, and checked plans.

`build_problem` turns an experiment config and a learned model into an `AllocationProblem`;
`solve_allocation` solves it (formulation "strong": a makespan sweep over a route relaxation plus
exact windows; "arc": one tightened MILP; "paper": the paper's model) into a solver-neutral
`AllocationResult` (its `info` a `SolveInfo`); `check_plan` re-checks a plan against every rule,
independently of the solver. See docs/allocation.md.

Behind the API, by role: `_exact` (the "paper" and "arc" models, root cuts, the energy-only bound,
the build clock), `_decompose` (the "strong" formulation: makespan sweep, route labelling and
columns, repair, exact windows), `_search` (greedy, annealing, plan-level LNS), `_bounds` (the
horizon and one module per bound) and `_plans` (decoding, the earliest schedule, the checker).
"""

from __future__ import annotations

from capreq.allocate._plans import check_plan, next_legs, precedence_order
from capreq.allocate._policy import (
    POLICIES,
    PolicyInfeasibleError,
    TeamPolicy,
    apply_team_policy,
    policy_report,
    team_policy,
)
from capreq.allocate._problem import AllocationProblem, AllocationResult, EnergyModel, relative_gap
from capreq.allocate._scenario import (
    PAPER_A_T,
    PAPER_B_T,
    PAPER_CAPABILITIES,
    Scenario,
    ScenarioConfig,
    build_problem,
    load_plan,
    paper_model,
    plan_tables,
    scenario_config,
    schedule_table,
)
from capreq.allocate._solve import DEFAULT_FORMULATION, FORMULATIONS, Formulation, solve_allocation
from capreq.allocate._solve_info import SolveInfo
from capreq.allocate._solvers import SOLVERS, SolveOutcome, available_solvers

__all__ = [
    "DEFAULT_FORMULATION",
    "FORMULATIONS",
    "PAPER_A_T",
    "PAPER_B_T",
    "PAPER_CAPABILITIES",
    "POLICIES",
    "SOLVERS",
    "AllocationProblem",
    "AllocationResult",
    "EnergyModel",
    "Formulation",
    "PolicyInfeasibleError",
    "Scenario",
    "ScenarioConfig",
    "SolveInfo",
    "SolveOutcome",
    "TeamPolicy",
    "apply_team_policy",
    "available_solvers",
    "build_problem",
    "check_plan",
    "load_plan",
    "next_legs",
    "paper_model",
    "plan_tables",
    "policy_report",
    "precedence_order",
    "relative_gap",
    "scenario_config",
    "schedule_table",
    "solve_allocation",
    "team_policy",
]
