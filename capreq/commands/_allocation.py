"""CLI commands of the allocation area: `capreq allocate` and `capreq bench allocate`.

The library loads when a command runs (each imports it inside), so `capreq --help` stays light (no
pandas). `capreq allocate` plans as the allocate stage does (`capreq.experiment.plan_with_policy`):
its --solver, --time-limit, --formulation and --seed are config overrides, set after --set.
"""

from __future__ import annotations

import os
import platform
from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

from capreq.artifacts import artifact_path
from capreq.commands._learning import parse_int_list
from capreq.commands._options import SET_OPTION, load_with_overrides, seed_option
from capreq.commands._writing import ALLOW_STALE_OPTION, check_fresh
from capreq.errors import ConfigError


def allocate_command(
    config_path: Path = typer.Argument(
        ..., metavar="CONFIG", help="Experiment YAML with an `allocation:` block."
    ),
    model: Path = typer.Option(
        None, "--model", help="A learned model.json (default: <data_dir>/<experiment>/model.json)."
    ),
    paper_tables: bool = typer.Option(False, "--paper-tables", help="Use the paper's Tables IV-V as A, b."),
    solver: str = typer.Option(None, help="cbc | highs (default: the config's, else highs)."),
    time_limit: float = typer.Option(None, "--time-limit", help="Seconds (default: the config's, 60)."),
    formulation: str = typer.Option(
        None, help="strong (capreq's default) | arc (one tightened MILP) | paper (the baseline)."
    ),
    execute: bool = typer.Option(False, "--execute", help="Also run the plan in the simulator."),
    seed: int = seed_option(None, "Seed of the plan's search and of the execution (default: the config's)."),
    allow_stale: bool = ALLOW_STALE_OPTION,
    sets: list[str] = SET_OPTION,
) -> None:
    """Plan teams, routes and a schedule with the learned (or the paper's) model and print them.

    The experiment's model is refused when it was learned from trials or labels that changed since
    (naming the stage to rerun), unless --allow-stale.
    """
    from rich.console import Console

    from capreq.experiment import execute_plan

    console = Console()
    options = _option_overrides(solver, time_limit, formulation, seed)
    config, problem, result, model_source = _plan(
        config_path, sets, options, model, paper_tables, allow_stale=allow_stale
    )
    _print_plan(console, problem, result, model_source)
    if not result.has_plan:
        raise typer.Exit(1)
    if execute:
        table, mission = execute_plan(config, problem, result, config.seed)
        _print_frame(console, "Execution in the simulator", table)
        console.print(
            f"mission completed at {mission:.1f} s; thresholds held: {int(table['met'].sum())}/{len(table)}"
        )


def _option_overrides(
    solver: str | None, time_limit: float | None, formulation: str | None, seed: int | None
) -> dict[str, Any]:
    """The options given, as the config overrides they stand for; a bad value is a usage error."""
    from capreq.allocate import FORMULATIONS, SOLVERS

    if solver is not None and solver not in SOLVERS:
        raise typer.BadParameter(
            f"unknown solver {solver!r}; choose from {list(SOLVERS)}", param_hint="--solver"
        )
    if formulation is not None and formulation not in FORMULATIONS:
        raise typer.BadParameter(
            f"unknown formulation {formulation!r}; choose from {list(FORMULATIONS)}",
            param_hint="--formulation",
        )
    if time_limit is not None and not time_limit > 0:
        raise typer.BadParameter(f"must be > 0 seconds, got {time_limit:g}", param_hint="--time-limit")
    given = {
        "allocation.solver": solver,
        "allocation.time_limit_s": time_limit,
        "allocation.formulation": formulation,
        # the allocate stage seeds the plan's search with config.seed: plans tie (the case study has
        # two at 1557.41) and the seed picks which one, so the same seed gives the pipeline's plan
        "seed": seed,
    }
    return {key: value for key, value in given.items() if value is not None}


def _plan(
    config_path: Path,
    sets: list[str],
    options: dict[str, Any],
    model_path: Path | None,
    paper_tables: bool,
    *,
    allow_stale: bool = False,
) -> tuple[Any, Any, Any, str]:
    """The config with --set and the options, the model, then the allocate stage's plan of them.

    Returns the config, the problem (with the team policy's filter), the result and the model's
    source for the first printed line.
    """
    from capreq.allocate import paper_model, scenario_config
    from capreq.config import apply_overrides
    from capreq.experiment import plan_with_policy, policy_inputs
    from capreq.model import CapabilityModel

    config = load_with_overrides(config_path, sets)
    if config.allocation is not None:  # without the section the options would make one up: say it is missing
        config = apply_overrides(config, options)
    scenario_config(config)  # the allocation section's errors come before the model's, as in the stage
    if paper_tables and model_path is not None:
        raise ConfigError("give either --model or --paper-tables, not both")
    if paper_tables:
        model, source = paper_model(config), "the paper's Tables IV-V"
    else:
        path = model_path or artifact_path(config.experiment_dir(), "model")
        if not Path(path).exists():
            raise ConfigError(
                f"{path}: no learned model (run `capreq run {config_path}` first, "
                f"or pass --model / --paper-tables)"
            )
        # the model of an experiment folder (the default, or one given with --model) is checked
        check_fresh(
            Path(path).parent, ("model",), allow_stale=allow_stale, config=config_path, reads=Path(path)
        )
        model, source = CapabilityModel.from_json(path), str(path)
    # allocation.teams: the team policy, with the experiment's labels and bootstrap refits
    labels, bootstrap = policy_inputs(config)
    problem, result, report = plan_with_policy(config, model, labels=labels, bootstrap=bootstrap)
    if report["policy"] != "nominal":
        source = f"{source}; teams {report['description']}"
    return config, problem, result, source


def _print_plan(console: Any, problem: Any, result: Any, source: str) -> None:
    """Teams, routes and schedule as rich tables, then the status line."""
    from capreq.allocate import check_plan, plan_tables, schedule_table

    console.print(
        f"model: {source}; C_d = {problem.energy_weight:g}, C_t = {problem.time_weight:g}, "
        f"team cap {problem.max_team_size}, energy per {problem.energy_model}"
    )
    if result.has_plan:
        plan, routes = plan_tables(result, problem)
        _print_frame(console, "Teams", plan)
        _print_frame(console, "Schedule", schedule_table(result, problem))
        _print_frame(console, "Routes (every agent leaves the depot and returns to it)", named_depot(routes))
        issues = check_plan(problem, result)
        console.print(f"plan check: {'ok' if not issues else '; '.join(issues)}")
    for line in status_lines(result):
        console.print(line, soft_wrap=True)  # one line each, however narrow the console


def named_depot(routes: Any) -> Any:
    """The routes table with the depot called "depot" where the planner's graph calls it s and u.

    Every agent's first leg leaves the start node s and its last leg reaches the end node u, both
    the one depot (``allocation.depot``); a task named "s" elsewhere in a route keeps its name.

    Examples
    --------
    >>> import pandas as pd
    >>> routes = pd.DataFrame(
    ...     {"agent": ["scout#1", "scout#1"], "leg": [0, 1], "from": ["s", "look"], "to": ["look", "u"]}
    ... )
    >>> named_depot(routes)[["from", "to"]].values.tolist()
    [['depot', 'look'], ['look', 'depot']]
    """
    routes = routes.copy()
    first = (routes["leg"] == 0) & (routes["from"] == "s")
    last = (routes["leg"] == routes.groupby("agent")["leg"].transform("max")) & (routes["to"] == "u")
    routes.loc[first, "from"] = "depot"
    routes.loc[last, "to"] = "depot"
    return routes


def status_lines(result: Any) -> list[str]:
    """What the status is and where the plan came from, in words that do not contradict each other.

    The heuristic's plan is kept on a tie, so "optimal" with source "heuristic" means the solver's
    bound proved the heuristic's plan optimal, not that the heuristic proved anything.
    """
    who = f"{result.formulation}/{result.solver}"
    if not result.has_plan:
        decided = {
            "infeasible": "infeasible: no plan exists",
            "undecided": "undecided: no plan found, and none proved impossible, within the time limit",
        }
        info = getattr(result, "info", None)  # a report read back without its info says "no plan"
        verdict = decided.get(getattr(info, "feasibility", None) or "", "no plan")
        lines = [f"status {result.status} ({who}): {verdict}", *([result.message] if result.message else [])]
        return lines + [f"would need: {need}" for need in getattr(info, "diagnosis", None) or []]
    if result.status == "optimal":
        origin = (
            f"the heuristic's plan; the {who} solve proved it optimal"
            if result.source == "heuristic"
            else f"the {who} solve's plan, proved optimal"
        )
    else:
        origin = (
            f"the heuristic's plan; the {who} solve found none better but did not prove it optimal"
            if result.source == "heuristic"
            else f"the {who} solve's plan, not proved optimal"
        )
    return [
        f"status {result.status}: {origin}",
        f"objective {result.objective:.2f}, bound {result.bound:.2f}, gap {result.gap:.2%}, "
        f"makespan {result.makespan:.1f} s, energy {result.energy:.1f}, {result.solve_seconds:.2f} s",
    ]


def _print_frame(console: Any, title: str, frame: Any) -> None:
    """A DataFrame as a rich table, as wide as its cells need (a narrow console cuts no names)."""
    from rich.measure import Measurement
    from rich.table import Table

    table = Table(title=title)
    for col in frame.columns:
        table.add_column(str(col), no_wrap=True)
    for row in frame.itertuples(index=False):
        table.add_row(*[f"{v:.1f}" if isinstance(v, float) else str(v) for v in row])
    # rich fits a table to the console (80 columns on a pipe) by cutting cells to "smallbot_…";
    # print it at its natural width instead: a terminal wraps a long line, it does not lose text
    natural = Measurement.get(console, console.options.update_width(10_000), table).maximum
    width = console.width
    console.width = max(width, natural)
    try:
        console.print(table)
    finally:
        console.width = width


def bench_allocate_command(
    quick: bool = typer.Option(False, help="1 seed per size, 20 s limit, sizes 5 and 10 (a few minutes)."),
    seeds: int = typer.Option(2, min=1, help="Random instances per size (2: about 15 min)."),
    sizes: str = typer.Option("5,10,15,20", help="Task counts of the random instances."),
    family: str = typer.Option(
        "random",
        help="random (batteries 150) | fleet (batteries from a plan built without a solver: feasible by "
        "construction, plus one deadline instance per size that is infeasible by construction).",
    ),
    time_limit: float = typer.Option(60.0, "--time-limit", help="Seconds per solve."),
    solvers: str = typer.Option("highs", help="Comma-separated: cbc, highs."),
    formulations: str = typer.Option(
        "paper,strong",
        help="Comma-separated: paper (the baseline), "
        "arc (capreq's single tightened MILP), strong (capreq's default).",
    ),
    out: Path = typer.Option(Path("data/bench/allocate.json"), help="Where the numbers go."),
    peers: str = typer.Option(
        "", help="Comma-separated routing peers on routing instances: ortools, pyvrp (the [bench] extra)."
    ),
    peer_sizes: str = typer.Option("20,50", "--peer-sizes", help="Task counts of the routing instances."),
    peer_families: str = typer.Option(
        "tsp,minsum,minmax,mixed,mixed_energy",
        "--peer-families",
        help="Routing families to run the peers on.",
    ),
    background_load: int = typer.Option(
        0,
        "--background-load",
        min=0,
        help="CPU-burning processes to run beside the whole bench, stopped after it (a known load).",
    ),
) -> None:
    """Time to optimal / gap at the limit: the plain paper model vs capreq's default, same run."""
    from rich.console import Console

    from capreq.allocate import FORMULATIONS
    from capreq.bench._load import background_load as load_of
    from capreq.bench.allocate import (
        FAMILIES,
        peer_summary,
        run_bench,
        run_peers,
        summary,
        to_markdown,
        write_bench,
    )

    console = Console()
    size_list = [int(s) for s in sizes.split(",") if s.strip()]
    if quick:
        seeds, time_limit, size_list = 1, 20.0, [m for m in size_list if m <= 10]
    solver_list = [s.strip() for s in solvers.split(",") if s.strip()]
    form_list = [f.strip() for f in formulations.split(",") if f.strip()]
    unknown = sorted(set(form_list) - set(FORMULATIONS))
    if unknown:
        raise typer.BadParameter(
            f"unknown formulation(s) {unknown}; choose from {list(FORMULATIONS)}", param_hint="--formulations"
        )
    chosen = [f for f in form_list if f in FORMULATIONS]  # all of them (checked above), as Formulations
    peer_list, peer_table = [p.strip() for p in peers.split(",") if p.strip()], None
    family_list = [f.strip() for f in peer_families.split(",") if f.strip()]
    if peer_list:
        _check_peers(peer_list, family_list)
    if family not in FAMILIES:
        raise typer.BadParameter(
            f"unknown family {family!r}; choose from {list(FAMILIES)}", param_hint="--family"
        )
    load_before = os.getloadavg()
    with load_of(background_load):
        df = run_bench(
            size_list, seeds, time_limit, solver_list, chosen, progress=console.print, family=family
        )
        if peer_list:
            peer_size_list = [int(s) for s in peer_sizes.split(",") if s.strip()]
            peer_table = run_peers(family_list, peer_size_list, seeds, time_limit, peer_list, console.print)
        load_after = os.getloadavg()
    console.print(to_markdown(summary(df)))
    if peer_table is not None:
        console.print(to_markdown(peer_summary(peer_table, peer_list)))
    write_bench(
        df,
        out,
        {
            "time_limit_s": time_limit,
            "seeds": seeds,
            "sizes": size_list,
            "solvers": solver_list,
            "formulations": form_list,
            "family": family,
            "load_before": list(load_before),
            "load_after": list(load_after),
            "background_load": background_load,
            "cpus": os.cpu_count(),
            "machine": platform.platform(),
            "note": "shared machine: absolute times are noisy",
            "peers": peer_list,
            "peer_families": family_list if peer_list else [],
        },
        peer_table,
        peer_list,
    )
    console.print(f"wrote {out}")


def _check_peers(peer_list: list[str], family_list: list[str]) -> None:
    """Name an unknown peer or family, or a peer that is not installed, before any solve."""
    import importlib.util

    from capreq.bench._peers import FAMILIES, PEERS

    unknown = sorted(set(peer_list) - set(PEERS))
    if unknown:
        raise typer.BadParameter(
            f"unknown peer(s) {unknown}; choose from {sorted(PEERS)}", param_hint="--peers"
        )
    bad = sorted(set(family_list) - set(FAMILIES))
    if bad:
        raise typer.BadParameter(
            f"unknown famil(ies) {bad}; choose from {list(FAMILIES)}", param_hint="--peer-families"
        )
    missing = [p for p in peer_list if importlib.util.find_spec(p) is None]
    if missing:
        raise typer.BadParameter(f"{missing} not installed: pip install -e '.[bench]'", param_hint="--peers")


def bench_bounds_command(
    sizes: list[str] = typer.Option(None, help="Task counts of the fleet instances: '20,30,50' (default)."),
    seeds: list[str] = typer.Option(None, help="Instance seeds: '0-4' (default; 3, 4 not tuned on)."),
    seconds: float = typer.Option(3.0, help="Seconds per LP (a 60 s solve gives the flow bound 3 s)."),
    out: Path = typer.Option(Path("data/bench/allocate_bounds.json"), help="JSON output."),
) -> None:
    """What each part of the type-flow bound adds on the fleet instances (bounds marked * ran out of time)."""
    from capreq.bench.bounds import run_bench

    chosen_sizes = parse_int_list(sizes, "--sizes") or [20, 30, 50]
    chosen_seeds = parse_int_list(seeds, "--seeds") or [0, 1, 2, 3, 4]
    result = run_bench(chosen_sizes, chosen_seeds, seconds, out)
    load = sum(result["meta"]["load_before"]) / 3
    typer.echo(f"wrote {out}; mean load before {load:.1f}")


# What this area adds to the command line (capreq.commands.register reads these tables).
COMMANDS: dict[str, Callable[..., None]] = {
    "allocate": allocate_command,
}
BENCH_COMMANDS: dict[str, Callable[..., None]] = {
    "allocate": bench_allocate_command,
    "bounds": bench_bounds_command,
}
