"""CLI command of the export area: `capreq export` (the learned model for other planners).

The library loads when a command runs (each imports it inside), so `capreq --help` stays light (no
pandas).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from capreq.commands._options import SET_OPTION, load_with_overrides
from capreq.commands._writing import ALLOW_STALE_OPTION, check_fresh
from capreq.errors import DataError

if TYPE_CHECKING:
    from capreq.export import PlannerProblem

FORMAT_HELP = (
    "itags (ITAGS-style trait JSON) | strata (STRATA's Q, Y* as .npz) | "
    "lp (A y >= b as .lp, or MPS when --out ends in .mps) | json (capreq's model JSON)."
)


def export_command(
    model_json: Path = typer.Argument(..., metavar="MODEL_JSON", help="A learned model.json."),
    fmt: str = typer.Option(..., "--format", "-f", help=FORMAT_HELP),
    out: Path = typer.Option(
        None, "--out", "-o", help="File to write (default: model.<format> beside MODEL_JSON)."
    ),
    config: Path = typer.Option(
        None, "--config", "-c", help="Experiment config: its `allocation:` fleet goes into the export."
    ),
    plan: Path = typer.Option(
        None, "--plan", help="An allocation_report.json: the agents its routes use go in as the fleet."
    ),
    sets: list[str] = SET_OPTION,
    allow_stale: bool = ALLOW_STALE_OPTION,
) -> None:
    """Write the learned A, b (and the fleet) in a format another planner reads."""
    from capreq.export import (
        DEFAULT_NAMES,
        FORMATS,
        PlannerProblem,
        export_problem,
        fleet_from_config,
        fleet_from_plan,
    )

    if fmt not in FORMATS:
        raise typer.BadParameter(
            f"unknown format {fmt!r}; choose from {list(FORMATS)}", param_hint="--format"
        )
    if config is not None and plan is not None:
        raise typer.BadParameter(
            "give either --config or --plan for the fleet, not both", param_hint="--plan"
        )
    if sets and config is None:
        raise typer.BadParameter("overrides fields of the --config: give --config too", param_hint="--set")
    check_fresh(model_json.parent, ("model",), allow_stale=allow_stale, reads=model_json)
    problem = _load_problem(model_json)
    if config is not None:
        fleet = fleet_from_config(load_with_overrides(config, sets), problem.model)
        problem = PlannerProblem(problem.model, fleet)
    elif plan is not None:
        problem = PlannerProblem(problem.model, fleet_from_plan(plan, problem.model))
    path = export_problem(problem, out or model_json.with_name(DEFAULT_NAMES[fmt]), fmt)
    fleet = problem.fleet_by_type()
    model = problem.model
    typer.echo(
        f"wrote {path} ({fmt}: {len(model.agent_types)} agent types, {len(model.capabilities)} "
        f"capabilities, {len(model.tasks)} tasks; fleet {fleet if fleet is not None else 'none'})"
    )


def _load_problem(path: Path) -> PlannerProblem:
    """The model.json as a problem without a fleet (its features read), its file named in any error."""
    from capreq.export import PlannerProblem, check_entries, model_features
    from capreq.io import read_json
    from capreq.model import CapabilityModel

    if not path.exists():
        raise DataError(f"{path}: model file not found")
    if path.is_dir():
        raise DataError(f"{path}: is a folder; give the model.json in it")
    try:
        doc = read_json(path)
    except (OSError, ValueError) as exc:  # ValueError: not JSON, or not UTF-8 text
        raise DataError(f"{path}: not a capreq model.json (not JSON text: {exc})") from None
    if not isinstance(doc, dict):
        raise DataError(
            f"{path}: not a capreq model.json (a JSON {type(doc).__name__}, not an object with "
            "agent_types, capabilities, tasks, A and b)"
        )
    model_features(doc, path)  # an unknown word is named before the fields it would need
    try:
        model = CapabilityModel.from_dict(doc)
    except (ValueError, KeyError, TypeError) as exc:
        raise DataError(f"{path}: not a capreq model.json ({exc})") from None
    try:
        check_entries(model)  # NaN, infinite or negative entries: no format may carry them
    except DataError as exc:
        raise DataError(f"{path}: {exc}") from None
    return PlannerProblem(model)


# What this area adds to the command line (capreq.commands.register reads these tables).
COMMANDS: dict[str, Callable[..., None]] = {
    "export": export_command,
}
