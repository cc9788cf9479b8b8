"""CLI command of the plan-reliability area: `capreq execute CONFIG --seeds N`.

The library loads when a command runs (each imports it inside), so `capreq --help` stays light (no
pandas).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

from capreq.commands._options import SET_OPTION, load_with_overrides
from capreq.commands._writing import ALLOW_STALE_OPTION, check_fresh


def execute_command(
    config_path: Path = typer.Argument(
        ..., metavar="CONFIG", help="Experiment YAML with an `allocation:` block."
    ),
    seeds: int = typer.Option(50, "--seeds", min=1, help="Executions, under seeds seed+1 ... seed+N."),
    sets: list[str] = SET_OPTION,
    workers: int = typer.Option(None, "--workers", min=1, help="Processes (default: sim.workers)."),
    time_limit: float = typer.Option(
        None, "--time-limit", help="Seconds for the solve (default: the config's)."
    ),
    allow_stale: bool = ALLOW_STALE_OPTION,
) -> None:
    """Plan with the learned model and the config's team policy, then run the plan under many seeds.

    Prints the plan's teams with their evidence, each task's success rate with a 95 % interval,
    and last `all thresholds met in X of N runs`. A model learned from trials or labels that changed
    since is refused (naming the stage to rerun), unless --allow-stale.
    """
    from rich.console import Console

    from capreq.experiment import execute_seeds, execution_seeds, experiment_inputs, plan_with_policy

    console = Console()
    config = load_with_overrides(config_path, sets)
    check_fresh(config.experiment_dir(), ("model",), allow_stale=allow_stale, config=config_path)
    model, labels, bootstrap = experiment_inputs(config)
    problem, result, report = plan_with_policy(
        config, model, labels=labels, bootstrap=bootstrap, time_limit_s=time_limit
    )
    _print_policy(console, report, result)
    if not result.has_plan:
        console.print(f"no plan: status {result.status}; {result.message}")
        raise typer.Exit(1)
    _runs, rates = execute_seeds(
        config, problem, result, execution_seeds(config, seeds), workers=workers or config.sim.workers
    )
    _print_rates(console, rates)
    total = rates.iloc[-1]
    console.print(f"all thresholds met in {int(total['met'])} of {int(total['runs'])} runs")


def _print_policy(console: Any, report: dict[str, Any], result: Any) -> None:
    """The policy, whether it held, each team's evidence, and the plan's cost."""
    from rich.table import Table

    table = Table(title=f"Teams under policy {report['description']}")
    for col in ("task", "team", "pi", "evidence"):
        table.add_column(col)
    for row in report["teams"]:
        pi = "-" if row["pi"] is None else f"{row['pi']:.3f}"
        table.add_row(row["task"], row["team_id"], pi, row["evidence"])
    console.print(table)
    console.print(
        f"policy {report['policy']} {'held' if report['held'] else 'did NOT hold'}; status {result.status}: "
        f"objective {result.objective:.2f}, makespan {result.makespan:.1f} s, energy {result.energy:.1f}"
    )


def _print_rates(console: Any, rates: Any) -> None:
    """Per task its success rate and the 95 % Wilson interval."""
    from rich.table import Table

    table = Table(title="Success rate per task (95 % Wilson interval)")
    for col in ("task", "team", "met", "rate", "interval"):
        table.add_column(col)
    for row in rates.itertuples(index=False):
        table.add_row(
            str(row.task),
            str(row.team_id),
            f"{row.met}/{row.runs}",
            f"{row.rate:.2f}",
            f"{row.low:.2f}-{row.high:.2f}",
        )
    console.print(table)


def bench_uncertainty_command(
    config_path: Path = typer.Argument(
        Path("configs/paper_case_study.yaml"), metavar="CONFIG", help="The case study (with its labels)."
    ),
    refits: int = typer.Option(200, help="Bootstrap refits of the case study."),
    case_refits: int = typer.Option(100, "--case-refits", help="Refits per synthetic case."),
    cases: str = typer.Option("0,1,2,3,4,5,6,7", help="Synthetic cases of the calibration table."),
    seeds: int = typer.Option(50, "--seeds", min=1, help="Executions per policy."),
    workers: int = typer.Option(2, min=1, help="Processes."),
    out: Path = typer.Option(Path("data/bench/uncertainty.json"), help="Where the numbers go."),
    sets: list[str] = SET_OPTION,
) -> None:
    """Bootstrap refits (serial, parallel), pi calibration (synthetic cases), plan reliability per policy."""
    from capreq.bench.uncertainty import run_bench

    run_bench(
        load_with_overrides(config_path, sets),
        n_boot=refits,
        cases=[int(c) for c in cases.split(",") if c.strip()],
        case_boot=case_refits,
        n_seeds=seeds,
        workers=workers,
        out=out,
        progress=print,
    )
    print(f"wrote {out}")


# What this area adds to the command line (capreq.commands.register reads these tables).
COMMANDS: dict[str, Callable[..., None]] = {
    "execute": execute_command,
}
BENCH_COMMANDS: dict[str, Callable[..., None]] = {
    "uncertainty": bench_uncertainty_command,
}
