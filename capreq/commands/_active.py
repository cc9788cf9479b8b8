"""CLI commands of active learning: `capreq labels-oc` (sequential labels) and `capreq bench active`.

The library loads when a command runs (each imports it inside), so `capreq --help` stays light (no
pandas).
`capreq propose` writes into the experiment folder under its lock (capreq/commands/_writing.py).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import typer

from capreq.artifacts import artifact_path
from capreq.commands._learning import parse_int_list
from capreq.commands._options import SET_OPTION, load_with_overrides
from capreq.commands._writing import experiment_writer


def labels_oc_command(
    config_path: Path = typer.Argument(..., help="Experiment config (its labeling section and sim.trials)."),
    modes: str = typer.Option("none,curtail,sprt", help="Sequential modes to compare."),
    png: Path | None = typer.Option(None, help="Also draw the operating characteristic to this PNG."),
    set_: list[str] = SET_OPTION,
) -> None:
    """Exact acceptance probability and expected trials of each stopping rule vs the true success rate."""
    import numpy as np

    from capreq.trials import StoppingRule, operating_characteristic

    config = load_with_overrides(config_path, set_)
    p = np.round(np.arange(0.5, 1.0001, 0.05), 2)
    tables = {}
    for mode in [m.strip() for m in modes.split(",") if m.strip()]:
        labeling = config.labeling.model_copy(update={"sequential": mode})
        rule = StoppingRule.from_config(config.model_copy(update={"labeling": labeling}))
        tables[mode] = operating_characteristic(rule, p)
    typer.echo(
        f"Each row is a team whose trials succeed with probability p: `accept` is the chance the "
        f"labeling rule ({config.labeling.rule}, P >= {config.labeling.min_probability:g}, at most "
        f"{config.sim.trials} trials) labels it valid, `E[trials]` the trials it runs on average, per "
        "stopping mode (none runs them all; curtail and sprt stop once the label is decided).\n"
    )
    header = " | ".join(f"{m} accept | {m} E[trials]" for m in tables)
    typer.echo(f"| p | {header} |\n|---|" + "---|---|" * len(tables))
    for i, value in enumerate(p):
        cells = " | ".join(f"{t['accept'][i]:.3f} | {t['expected_trials'][i]:.2f}" for t in tables.values())
        typer.echo(f"| {value:.2f} | {cells} |")
    if png is not None:
        from capreq.viz import plot_operating_characteristic

        plot_operating_characteristic(tables, png, config.labeling.min_probability)
        typer.echo(f"wrote {png}")


def bench_active_command(
    cases: list[str] = typer.Option(None, help="Cases of the paper's Table: '0-7' (default all)."),
    seeds: int = typer.Option(1, min=1, help="Seeds per case."),
    batch: int = typer.Option(5, min=1, help="Teams per task the active sampler asks per round."),
    max_per_task: int = typer.Option(300, min=10, help="Labelled teams per task at which active gives up."),
    out: Path = typer.Option(Path("data/bench/active.json"), help="Output JSON."),
    seed_start: int = typer.Option(0, min=0, help="The first seed."),
    query: str = typer.Option(
        "proportional", help="The sampler's query: proportional, disagreement, range or centre."
    ),
    sampler_seeds: int = typer.Option(
        1, min=1, help="With --case-study: sampler seeds (the config's seed, +1, ...) to run."
    ),
    case_study: Path | None = typer.Option(
        None, "--case-study", help="Instead: this config's paper scheme vs active + curtail, on every team."
    ),
) -> None:
    """Labelled teams per task to reach <= 0.5 % error of the learned A, b: active vs random sampling."""
    from capreq.bench import active

    if case_study is not None:
        active.run_case_study(case_study, query=query, seeds=sampler_seeds)
        return
    result = active.run(
        parse_int_list(cases, "--cases") or list(range(8)),
        seeds,
        batch=batch,
        max_per_task=max_per_task,
        out=out,
        seed_start=seed_start,
        query=query,
    )
    typer.echo(f"wrote {out} (mean ratio {result['mean_ratio']})")


def propose_command(
    config_path: Path = typer.Argument(..., help="Experiment config; its trials so far are the state."),
    n: int = typer.Option(10, "--n", min=1, help="Teams to propose."),
    out: Path | None = typer.Option(None, help="The CSV to write (default data/<experiment>/proposed.csv)."),
    set_: list[str] = SET_OPTION,
) -> None:
    """Write the next teams to try as a CSV in the import format, results left blank."""
    from capreq.experiment import propose_trials
    from capreq.io import read_parquet, write_with

    config = load_with_overrides(config_path, set_)
    trials_path = artifact_path(config.experiment_dir(), "trials")
    target = out or config.experiment_dir() / "proposed.csv"
    with experiment_writer(config.experiment_dir(), target=target):
        trials = read_parquet(trials_path) if trials_path.exists() else None
        proposal = propose_trials(config, trials, n)
        if proposal.empty:
            typer.echo("nothing is left to learn: every team of every task is labelled or implied")
            return
        write_with(target, lambda handle: handle.write(proposal.to_csv(index=False).encode()))
    typer.echo(proposal.groupby("task", sort=False)["team"].nunique().to_string())
    typer.echo(
        f"wrote {len(proposal)} trials of {proposal[['task', 'team']].drop_duplicates().shape[0]} teams "
        f"to {target}; fill in completed and completion_s, then run "
        f"capreq import-trials {target} {config_path} --append"
    )


# What this area adds to the command line (capreq.commands.register reads these tables).
COMMANDS: dict[str, Callable[..., None]] = {
    "propose": propose_command,
    "labels-oc": labels_oc_command,
}
BENCH_COMMANDS: dict[str, Callable[..., None]] = {
    "active": bench_active_command,
}
