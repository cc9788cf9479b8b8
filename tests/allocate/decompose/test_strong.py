"""The makespan sweep: route listing, the relaxation's bounds, interval cover, and exact agreement."""

from __future__ import annotations

import dataclasses
import itertools
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from capreq.allocate import AllocationProblem, check_plan, solve_allocation
from capreq.allocate._bounds import make_bounds, makespan_floor
from capreq.allocate._decompose import RouteColumn, dominant_orders, enumerate_routes, repair, sweep
from capreq.allocate._decompose import _windows as windows
from capreq.allocate._decompose._strong import _relaxation, applicable
from capreq.allocate._exact import edges
from capreq.allocate._plans import schedule
from capreq.allocate._search import heuristic_plan
from capreq.allocate._teams import preprocess
from capreq.bench.allocate import random_instance
from capreq.cli import app
from tests.allocate.helpers import SOLVERS, line_problem


def _routes(problem, horizon: float = 1e4):
    """Every listed route of a problem within a horizon, as (type, tasks) -> column."""
    pre = preprocess(problem)
    bounds = make_bounds(problem, pre, None)
    allowed = [set(edges(problem, pre, None, k)) for k in range(problem.n_types)]
    columns = enumerate_routes(problem, pre, horizon, bounds.earliest, bounds.tail, allowed)
    assert columns is not None
    return {(c.agent_type, c.tasks): c for c in columns}


def test_routes_of_two_tasks_on_a_line_are_every_order_of_every_subset() -> None:
    """Tasks at 10 m and 20 m, speed 1, stay 5: four routes with their energies and durations."""
    problem = line_problem([10.0, 20.0], [1.0, 1.0], [1], [1.0], [1.0])
    listed = _routes(problem)
    assert set(listed) == {(0, (0,)), (0, (1,)), (0, (0, 1)), (0, (1, 0))}
    assert listed[0, (0,)].energy == pytest.approx(20.0)
    assert listed[0, (0,)].duration == pytest.approx(25.0)
    assert listed[0, (0, 1)].duration == pytest.approx(50.0)
    assert listed[0, (1, 0)].energy == pytest.approx(40.0)


def test_energy_limit_and_horizon_drop_routes() -> None:
    """Tasks 10 m either side: a 39-unit battery keeps the two out-and-back routes only; a 30 s
    horizon on the 10 m / 20 m line keeps only the near task's route."""
    battery = _routes(line_problem([10.0, -10.0], [1.0, 1.0], [1], [1.0], [1.0], limit=39.0))
    assert set(battery) == {(0, (0,)), (0, (1,))}
    short = _routes(line_problem([10.0, 20.0], [1.0, 1.0], [1], [1.0], [1.0]), horizon=30.0)
    assert set(short) == {(0, (0,))}


def test_listing_stops_past_its_limit() -> None:
    """More routes than the limit: None (the caller falls back), not a truncated list."""
    problem = random_instance(6, 0)
    pre = preprocess(problem)
    bounds = make_bounds(problem, pre, None)
    allowed = [set(edges(problem, pre, bounds, k)) for k in range(problem.n_types)]
    listed = enumerate_routes(problem, pre, bounds.horizon, bounds.earliest, bounds.tail, allowed, limit=5)
    assert listed is None


def test_dominant_orders_keep_the_pareto_orders_of_each_task_set() -> None:
    """Of three orders of one set, the one beaten on energy and fit goes; other sets stay."""
    cols = [
        RouteColumn(0, (0, 1), 10.0, 50.0, 60.0),
        RouteColumn(0, (1, 0), 12.0, 40.0, 45.0),
        RouteColumn(0, (0, 1, 2), 5.0, 1.0, 1.0),
        RouteColumn(1, (0, 1), 11.0, 70.0, 70.0),
    ]
    cols.append(RouteColumn(0, (1, 0), 13.0, 40.0, 50.0))  # worse than the second on both
    kept = dominant_orders(cols)
    assert cols[4] not in kept and len(kept) == 4


@pytest.mark.parametrize("seed", [0, 1])
def test_sweep_intervals_cover_the_makespans_and_bound_the_optimum(seed: int) -> None:
    """Intervals tile [floor, horizon] without holes, and none claims more than the optimum's cost."""
    problem = random_instance(5, seed)
    pre = preprocess(problem)
    start = heuristic_plan(problem, pre, seconds=5, rng=np.random.default_rng(0))
    assert start is not None
    built = _relaxation(problem, pre, start.plan.objective, "highs", 2, 10.0, {})
    assert built is not None and built.above is None
    floor = makespan_floor(problem, built.bounds)
    swept = sweep(built.relaxation, built.bounds.horizon, floor, start.plan.objective, 30.0)
    assert swept.complete
    tiles = sorted(swept.intervals, key=lambda iv: -iv.high)
    assert tiles[0].high == pytest.approx(built.bounds.horizon)
    for upper, lower in itertools.pairwise(tiles):
        assert lower.high == pytest.approx(upper.low)
    assert tiles[-1].low <= floor + 1e-9
    best = solve_allocation(problem, time_limit_s=30, formulation="arc")
    assert best.status == "optimal"
    holding = [iv for iv in swept.intervals if iv.low - 1e-6 <= best.makespan <= iv.high + 1e-6]
    assert all(iv.bound <= best.objective + 1e-6 for iv in holding)
    assert min(iv.bound for iv in swept.intervals) <= best.objective + 1e-6


CASES = [(solver, 5, seed) for solver in SOLVERS for seed in (1, 3)] + [("highs", 7, 1)]


@pytest.mark.parametrize(("solver", "tasks", "seed"), CASES)
def test_sweep_and_arc_model_prove_the_same_optimum(solver: str, tasks: int, seed: int) -> None:
    """The default (sweep and windows) and the single arc MILP agree; the sweep really ran."""
    problem = random_instance(tasks, seed)
    default = solve_allocation(problem, solver=solver, time_limit_s=60)
    arc = solve_allocation(problem, solver=solver, time_limit_s=60, formulation="arc")
    assert default.status == arc.status == "optimal"
    assert default.objective == pytest.approx(arc.objective, rel=1e-5)
    assert default.info.sweep_steps is not None and default.info.sweep_steps >= 1
    assert check_plan(problem, default) == []


def test_sweep_beats_a_poor_start_with_a_window_plan() -> None:
    """Started from the heuristic, the 7-task instance needs a window to reach the optimum."""
    problem = random_instance(7, 0)
    result = solve_allocation(problem, time_limit_s=60)
    assert result.status == "optimal" and result.source == "milp"
    assert result.info.heuristic_objective is not None
    assert result.info.heuristic_objective > result.objective + 1e-6
    assert check_plan(problem, result) == []


def test_sweep_is_skipped_where_it_does_not_apply() -> None:
    """The paper's type-level energy and an energy-free objective go to the arc model."""
    problem = random_instance(4, 0)
    pre = preprocess(problem)
    assert applicable(problem, pre)
    roomy = np.full(problem.n_types, 2000.0)  # the type-level row needs room for a whole type
    for changed in (
        dict(energy_model="type", energy_limit=roomy),
        dict(energy_weight=0.0),
        dict(time_weight=0.0),
    ):
        other = dataclasses.replace(problem, **changed)
        assert not applicable(other, preprocess(other))
        result = solve_allocation(other, time_limit_s=10)
        assert "sweep_steps" not in result.info.to_dict()
        assert result.status in ("optimal", "feasible") and check_plan(other, result) == []


def _two_type_problem():
    """Two tasks 10 m either side of the depot; each needs one agent of each of two types."""
    nodes = np.array([[10.0, 0.0], [-10.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    dist = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)

    return AllocationProblem(
        np.eye(2),
        np.ones((2, 2)),
        np.array([1, 1]),
        np.stack([dist, dist]),
        np.full((2, 2), 5.0),
        np.stack([dist, dist]),
        np.full(2, 100.0),
    )


def test_repair_untangles_crossing_routes() -> None:
    """Agents visiting the two shared tasks in opposite orders deadlock; the repair orders both alike."""
    problem = _two_type_problem()
    crossing = [(0, [2, 0, 1, 3]), (1, [2, 1, 0, 3])]
    with pytest.raises(ValueError):
        schedule(problem, crossing)
    fixed = repair(problem, crossing, np.random.default_rng(0))
    assert fixed is not None
    routes, plan = fixed
    assert routes[0][1] == routes[1][1]  # one global order
    assert plan.makespan == pytest.approx(10 + 5 + 20 + 5 + 10)
    assert plan.energy == pytest.approx(80.0)


def test_same_problem_and_seed_give_the_same_plan() -> None:
    """The default solve is reproducible: routes, teams and objective repeat exactly."""
    problem = random_instance(6, 2)
    first, second = (solve_allocation(problem, time_limit_s=30, seed=3) for _ in range(2))
    assert first.routes == second.routes
    assert np.array_equal(first.teams, second.teams)
    assert first.objective == second.objective


def test_bench_command_writes_every_formulation_it_was_asked_for(tmp_path) -> None:
    """`capreq bench allocate --formulations arc,strong` writes both, checked; an unknown one is named."""
    out = tmp_path / "allocate.json"
    args = [
        "bench",
        "allocate",
        "--sizes",
        "3",
        "--seeds",
        "1",
        "--time-limit",
        "10",
        "--formulations",
        "arc,strong",
        "--out",
        str(out),
    ]
    done = CliRunner().invoke(app, args)
    assert done.exit_code == 0, done.output
    runs = json.loads(out.read_text())["runs"]
    assert {(r["instance"], r["formulation"]) for r in runs} == {
        (name, form) for name in ("case_study", "random3_s0") for form in ("arc", "strong")
    }
    assert all(r["checked"] and r["status"] == "optimal" for r in runs)
    bad = CliRunner().invoke(app, [*args[:-4], "--formulations", "fast", "--out", str(out)])
    assert bad.exit_code != 0 and "--formulations" in bad.output and "'fast'" in bad.output


def test_arc_only_window_decodes_its_flow(monkeypatch: pytest.MonkeyPatch) -> None:
    """With no listable routes a window is the arc model alone; its plan comes from the arc flow."""
    monkeypatch.setattr(windows, "add_route_columns", lambda *args, **kwargs: False)
    problem = random_instance(7, 0)
    result = solve_allocation(problem, time_limit_s=60)
    assert result.source == "milp" and result.routes
    monkeypatch.undo()
    other = solve_allocation(problem, time_limit_s=60)  # the same sweep, route columns listed
    # Each plan is no better than the other's proved bound (equal optima once both are proved).
    assert result.objective >= other.bound - 1e-2 and other.objective >= result.bound - 1e-2
    assert check_plan(problem, result) == []
