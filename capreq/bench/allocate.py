"""`capreq bench allocate`: the case study and seeded random instances, paper model vs capreq's default."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TypedDict

import numpy as np
import pandas as pd

from capreq.allocate import (
    DEFAULT_FORMULATION,
    PAPER_A_T,
    PAPER_B_T,
    AllocationProblem,
    EnergyModel,
    Formulation,
    check_plan,
    solve_allocation,
)
from capreq.bench._fleet import cut_deadline, with_known_batteries
from capreq.bench._record import write_result
from capreq.status import SolverStatus


class _Layout(TypedDict):
    """Where the depot and the tasks are (m)."""

    depot: tuple[float, float]
    tasks: list[tuple[float, float]]


# The case study's agent physics (configs/paper_case_study.yaml): speed m/s and energy per metre.
CASE_SPEED = np.array([0.25, 0.25, 0.25, 0.25, 0.25])
CASE_ENERGY_PER_M = np.array([0.6, 0.7, 1.0, 1.2, 1.5])
CASE_THRESHOLDS = np.array([190.0, 110.0, 130.0, 140.0, 90.0])  # the paper's Table III
CASE_LAYOUT: _Layout = {
    "depot": (15.0, 0.0),
    "tasks": [(4.0, 24.0), (26.0, 22.0), (24.0, 8.0), (10.0, 10.0), (16.0, 27.0)],
}
ENERGY_LIMIT = 150.0


def layout_problem(
    points: np.ndarray, depot: tuple[float, float], kinds: np.ndarray, energy_model: EnergyModel = "agent"
) -> AllocationProblem:
    """A problem on the paper's learned model: tasks of the given kinds (0-4) at the given points."""
    nodes = np.vstack([points, [depot], [depot]])
    dist = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)
    n_types = len(CASE_SPEED)
    return AllocationProblem(
        capabilities=np.array(PAPER_A_T, float).T,
        requirements=np.array(PAPER_B_T, float).T[:, kinds],
        fleet=np.full(n_types, 4),
        travel_time=dist[None] / CASE_SPEED[:, None, None],
        task_time=np.repeat(CASE_THRESHOLDS[kinds][None], n_types, 0),
        travel_energy=dist[None] * CASE_ENERGY_PER_M[:, None, None],
        energy_limit=np.full(n_types, ENERGY_LIMIT),
        energy_weight=1.0,
        time_weight=1.0,
        max_team_size=4,
        energy_model=energy_model,
    )


def case_study() -> AllocationProblem:
    """The paper's case study: 5 tasks (one of each kind), 5 types x 4 agents, team cap 4."""
    return layout_problem(np.array(CASE_LAYOUT["tasks"]), CASE_LAYOUT["depot"], np.arange(5))


def random_instance(n_tasks: int, seed: int) -> AllocationProblem:
    """Seeded random tasks (uniform kinds and places) in the 30 x 30 m area, depot mid-south."""
    rng = np.random.default_rng([n_tasks, seed])
    points = rng.uniform(0.0, 30.0, size=(n_tasks, 2))
    return layout_problem(points, CASE_LAYOUT["depot"], rng.integers(0, 5, size=n_tasks))


FAMILIES = ("random", "fleet")


@dataclass
class Instance:
    """A bench instance: its name, problem, what is known of it (feasible or not, a plan's objective)."""

    name: str
    problem: AllocationProblem
    expected: str = ""  # "feasible" or "infeasible" when known by construction
    known_objective: float = float("nan")  # a checked plan built without a solver (an upper bound)
    note: str = ""  # why an infeasible instance is infeasible


def instances(sizes: list[int], seeds: int, family: str = "random") -> list[Instance]:
    """The case study, then `seeds` instances of each size of the family.

    "random": tasks of uniform kinds and places, batteries of 150 (feasibility unknown). "fleet":
    the same tasks with batteries from a plan built without a solver, plus its margin (feasible by
    construction, `capreq.bench._fleet`), and per size one instance with a deadline its forced work
    cannot keep (infeasible by construction; left out when a single task would need longer).
    """
    if family not in FAMILIES:
        raise ValueError(f"unknown instance family {family!r}; choose from {FAMILIES}")
    out = [Instance("case_study", case_study(), "feasible")]
    for m in sizes:
        for s in range(seeds):
            if family == "random":
                out.append(Instance(f"random{m}_s{s}", random_instance(m, s)))
                continue
            problem, plan = with_known_batteries(random_instance(m, s))
            out.append(Instance(f"fleet{m}_s{s}", problem, "feasible", plan.objective))
            cut = cut_deadline(problem) if s == 0 else None
            if cut is not None:  # small instances force too little work for a deadline proof
                out.append(Instance(f"deadline{m}_s{s}", cut[0], "infeasible", note=cut[1]))
    return out


def run_bench(
    sizes: list[int],
    seeds: int,
    time_limit_s: float,
    solvers: list[str],
    formulations: Sequence[Formulation] | None = None,
    progress: Callable[[str], None] | None = None,
    family: str = "random",
) -> pd.DataFrame:
    """Solve every instance with every formulation and solver; one row per solve.

    The instances are the paper's case study (5 tasks, one of each kind) and `seeds` seeded
    instances of each size of the family (see `instances`), all on the paper's learned model with
    the case study's agents.

    Parameters
    ----------
    sizes : list of int
        Task counts of the random instances.
    seeds : int
        Random instances per size.
    time_limit_s : float
        Seconds per solve.
    solvers : list of str
        "highs" and/or "cbc".
    formulations : sequence of {"strong", "arc", "paper"}, optional
        Default: the paper's model and capreq's default ("strong").
    progress : callable, optional
        Called with one line per solve.
    family : {"random", "fleet"}, default "random"
        The instance family (`instances`).

    Returns
    -------
    DataFrame
        One row per instance, solver and formulation: tasks, status, source, objective, bound, gap,
        seconds and seconds over the limit, the machine's load before the solve, the MILP's own
        state, the heuristic's objective, the floor and assignment bounds, the feasibility the solve
        decided and the one known by construction, the known plan's objective, the message, and
        whether `check_plan` passed.

    Examples
    --------
    A few seconds per instance and formulation, so the whole run is skipped here:

    >>> [case.name for case in instances([5], seeds=2)]
    ['case_study', 'random5_s0', 'random5_s1']
    >>> table = run_bench([5], 1, 20.0, ["highs"])  # doctest: +SKIP
    >>> table[["instance", "formulation", "status"]].values.tolist()  # doctest: +SKIP
    [['case_study', 'paper', 'optimal'], ['case_study', 'strong', 'optimal'], ...]
    """
    formulations = formulations or ["paper", DEFAULT_FORMULATION]
    _load_solvers()
    rows = []
    for case in instances(sizes, seeds, family):
        for solver in solvers:
            for formulation in formulations:
                rows.append(_solve_row(case, solver, formulation, time_limit_s))
                if progress:
                    row = rows[-1]
                    progress(
                        f"{case.name:>14} {solver:5} {formulation:6} {row['status']:11} "
                        f"obj {row['objective']:9.2f} gap {row['gap']:.4f} {row['seconds']:6.1f} s "
                        f"load {row['load']:.1f}"
                        + (f" | {row['message'][:90]}" if not row["checked"] else "")
                    )
    return pd.DataFrame(rows)


def _solve_row(case: Instance, solver: str, formulation: Formulation, time_limit_s: float) -> dict:
    """One timed solve of one instance, as a bench row."""
    problem, load = case.problem, os.getloadavg()[0]
    began = time.perf_counter()
    result = solve_allocation(problem, solver=solver, time_limit_s=time_limit_s, formulation=formulation)
    seconds = time.perf_counter() - began
    info = result.info
    return {
        "instance": case.name,
        "tasks": problem.n_tasks,
        "solver": solver,
        "formulation": formulation,
        "status": result.status,
        "source": result.source,
        "objective": result.objective,
        "bound": result.bound,
        "gap": result.gap,
        "seconds": seconds,
        "over_limit": seconds / time_limit_s,
        "load": load,
        "milp_state": info.milp_state or "",
        "heuristic_objective": info.heuristic_objective,
        "floor_bound": info.floor_bound,
        "assignment_bound": info.assignment_bound,
        "feasibility": info.feasibility or "",
        "expected": case.expected,
        "known_objective": case.known_objective,
        "message": result.message,
        "checked": not check_plan(problem, result) if result.has_plan else False,
        "info": info.to_dict(),  # every phase's time: where a solve over its limit spent it
    }


def _load_solvers() -> None:
    """Import cvxpy then PuLP once, so the first solve timed does not carry their import."""
    import cvxpy  # noqa: F401  # before pulp, as capreq.allocate does (else OSQP segfaults)
    import pulp  # noqa: F401


def summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per (set, tasks, solver, formulation): optimal count, seconds, gaps, decided feasibility, checks.

    The set is the instance name without its size and seed (case_study, random, fleet, deadline).
    """
    df = df.assign(set=df["instance"].str.extract(r"^([a-z_]+?)(?:\d+_s\d+)?$", expand=False))
    for col, default in (("feasibility", ""), ("over_limit", np.nan), ("load", np.nan)):
        if col not in df:  # records written before these columns
            df = df.assign(**{col: default})
    grouped = df.groupby(["set", "tasks", "solver", "formulation"], sort=True)
    out = grouped.agg(
        instances=("instance", "count"),
        optimal=("status", lambda s: int((s == SolverStatus.OPTIMAL).sum())),
        milp_found_plan=(
            "milp_state",
            lambda s: int(s.map(lambda v: bool(v) and SolverStatus(v).has_solution).sum()),
        ),
        beat_heuristic=("source", lambda s: int((s == "milp").sum())),  # strictly better
        median_s=("seconds", "median"),
        mean_gap=("gap", "mean"),
        max_gap=("gap", "max"),
        checked=("checked", "sum"),
        infeasible=("feasibility", lambda s: int((s == "infeasible").sum())),
        undecided=("feasibility", lambda s: int((s == "undecided").sum())),
        max_over_limit=("over_limit", "max"),
        max_load=("load", "max"),
    ).reset_index()
    return out


def to_markdown(table: pd.DataFrame) -> str:
    """A GitHub table of the summary."""
    cols = list(table.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for row in table.itertuples(index=False):
        cells = [f"{v:.3f}" if isinstance(v, float) else str(v) for v in row]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_bench(
    df: pd.DataFrame,
    path: Path,
    meta: dict,
    peers: pd.DataFrame | None = None,
    peer_names: Sequence[str] = (),
) -> None:
    """data/bench/allocate.json: every solve and the summary (and the peer runs, when there are any)."""
    records = df.replace({np.nan: None}).to_dict(orient="records")
    table = summary(df).replace({np.nan: None}).to_dict(orient="records")
    out: dict = {"meta": meta, "runs": records, "summary": table}
    if peers is not None and len(peers):
        out["peer_runs"] = peers.replace({np.nan: None}).to_dict(orient="records")
        out["peer_summary"] = (
            peer_summary(peers, peer_names).replace({np.nan: None}).to_dict(orient="records")
        )
    write_result(out, path)


def run_peers(
    families: Sequence[str],
    sizes: list[int],
    seeds: int,
    time_limit_s: float,
    peers: Sequence[str],
    progress: Callable[[str], None] | None = None,
) -> pd.DataFrame:
    """capreq against routing peers on instances they apply to; one row per instance.

    Every plan, capreq's and each peer's, is costed by capreq (C_d * energy + C_t * makespan of its
    earliest schedule) and checked by `check_plan`; see `capreq.bench._peers` for how each peer
    gets the objective.

    Parameters
    ----------
    families : sequence of str
        Routing families (`capreq.bench._peers.FAMILIES`: tsp, minsum, minmax, mixed, mixed_energy).
    sizes : list of int
        Task counts.
    seeds : int
        Instances per family and size.
    time_limit_s : float
        Seconds per solve, the same for capreq and every peer.
    peers : sequence of {"ortools", "pyvrp"}
        The peers (the `[bench]` extra).
    progress : callable, optional
        Called with one line per instance.

    Returns
    -------
    DataFrame
        Per instance: capreq's status, objective, bound, gap, seconds and check; per peer its
        objective under capreq's objective, seconds, check, whether it optimised that objective
        exactly, and capreq / peer.

    Examples
    --------
    >>> from capreq.bench._peers import routing_instance
    >>> routing_instance("tsp", 8, seed=0).fleet.tolist()
    [1]
    >>> table = run_peers(["tsp"], [8], 1, 5.0, ["ortools"])  # doctest: +SKIP
    """
    from capreq.bench._peers import PEERS, routing_instance

    unknown = sorted(set(peers) - set(PEERS))
    if unknown:
        raise ValueError(f"unknown peer(s) {unknown}; choose from {sorted(PEERS)}")
    _load_solvers()
    rows = []
    for family in families:
        for m in sizes:
            for seed in range(seeds):
                problem = routing_instance(family, m, seed)
                row = _capreq_row(problem, time_limit_s) | {"instance": f"{family}{m}_s{seed}"}
                row |= {"family": family, "tasks": m}
                for name in peers:
                    plan = PEERS[name](problem, time_limit_s, seed)
                    value = plan.objective if plan is not None else float("nan")
                    row |= {
                        f"{name}_objective": value,
                        f"{name}_seconds": plan.seconds if plan is not None else float("nan"),
                        f"{name}_checked": bool(plan is not None and plan.checked),
                        f"{name}_exact": bool(plan is not None and plan.exact),
                        f"{name}_ratio": row["objective"] / value if value > 0 else float("nan"),
                    }
                rows.append(row)
                if progress:
                    ratios = " ".join(f"{p} {row[f'{p}_ratio']:.4f}" for p in peers)
                    progress(
                        f"{row['instance']:>18} capreq {row['objective']:10.2f} gap {row['gap']:.4f} "
                        f"{row['seconds']:5.1f} s | capreq/peer: {ratios}"
                    )
    return pd.DataFrame(rows)


def _capreq_row(problem: AllocationProblem, time_limit_s: float) -> dict:
    """capreq's default solve of one instance, timed from outside."""
    began = time.perf_counter()
    result = solve_allocation(problem, time_limit_s=time_limit_s)
    return {
        "status": result.status,
        "objective": result.objective,
        "bound": result.bound,
        "gap": result.gap,
        "seconds": time.perf_counter() - began,
        "checked": not check_plan(problem, result) if result.has_plan else False,
        "over_limit": (time.perf_counter() - began) / time_limit_s,
    }


def peer_summary(df: pd.DataFrame, peers: Sequence[str]) -> pd.DataFrame:
    """Per family and size: capreq / the better peer (median and worst), capreq's gap, time over limit."""
    better = df[[f"{p}_objective" for p in peers]].min(axis=1)
    df = df.assign(vs_best=df["objective"] / better)
    grouped = df.groupby(["family", "tasks"], sort=False)
    return grouped.agg(
        instances=("instance", "count"),
        vs_best_median=("vs_best", "median"),
        vs_best_max=("vs_best", "max"),
        gap_max=("gap", "max"),
        seconds_max=("seconds", "max"),
        over_limit_max=("over_limit", "max"),
        checked=("checked", "sum"),
    ).reset_index()
